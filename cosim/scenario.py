"""Scenario settings: one TOML file with the tables [scenario], [controller], [nominal_model],
[plant], [disturbance] and [experiment]. The defaults are the paper scenario (`cosim/data/paper.toml`); a
user file only needs the keys it changes. Everything is checked here, before any throw runs."""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

PAPER_TOML = Path(__file__).with_name("data") / "paper.toml"
# [scenario] key -> (controller FMU parameter, plant.PlantConfig field): the physical facts written
# once and handed to both sides (None: that side has no copy)
FACTS = {
    "sample_period_s": ("Ts", "sample_period_s"),
    "link1_length_m": ("l1", "link1_length_m"),
    "link2_length_m": ("l2", "link2_length_m"),
    "gravity_m_per_s2": ("g", "gravity_m_per_s2"),
    "mark_x_m": ("x_e", "target_x_m"),
    "mark_y_m": ("y_e", "target_y_m"),
    "theta1_0_rad": ("theta1_0", None),
    "theta2_0_rad": ("theta2_0", None),
    "object_mass_kg": (None, None),
}
RIGID_NAMES = ("M11", "M12", "M22", "Mg1", "Mg2", "D1", "D2", "F1", "F2")
# FMU initial-estimate parameter -> the rigid-model parameter it estimates
ESTIMATE_OF = {"phi1_M12_0": "M12", "phi1_M11_0": "M11", "phi1_Mg1_0": "Mg1", "phi1_D1_0": "D1",
               "phi1_F1_0": "F1", "phi2_M12_0": "M12", "phi2_M22_0": "M22", "phi2_Mg2_0": "Mg2",
               "phi2_D2_0": "D2", "phi2_F2_0": "F2"}


@dataclass
class ExperimentSettings:
    """How throws are run and where results go."""
    n_throws: int = 10            # throws per controller
    seed: int = 1                 # seed of the plant's disturbance model
    t_max: float = 2.0            # s, a throw stops at the latest here
    out: str = "runs/paper"       # output folder (relative to the working directory)

    def __post_init__(self):
        _check_range("experiment.n_throws", self.n_throws, 1, 10000, integer=True)
        _check_range("experiment.seed", self.seed, 0, 2**63 - 1, integer=True)
        _check_range("experiment.t_max", self.t_max, 0.1, 60.0)


@dataclass
class NominalModel:
    """The nominal model (the nominal compensator's parameters and the proposed controller's
    initial estimates) as factors on the plant's true rigid parameters: `scale` for all nine,
    or one factor per parameter name (M11, M12, M22, Mg1, Mg2, D1, D2, F1, F2)."""
    scale: float = 0.8
    factors: dict = field(default_factory=dict)

    def __post_init__(self):
        _check_range("nominal_model.scale", self.scale, 0.1, 10.0)
        for name, value in self.factors.items():
            if name not in RIGID_NAMES:
                raise ValueError(f"unknown key '{name}' in [nominal_model]; allowed: scale, {', '.join(RIGID_NAMES)}")
            _check_range(f"nominal_model.{name}", value, 0.0, 10.0)

    def parameters(self, true_rigid: dict) -> dict:
        return {k: true_rigid[k] * self.factors.get(k, self.scale) for k in RIGID_NAMES}


@dataclass
class Scenario:
    controller: dict              # FMU parameters by name
    nominal_model: NominalModel
    plant: object                 # plant.PlantConfig
    disturbance: object           # plant.Disturbance
    experiment: ExperimentSettings
    source: str = "paper defaults"
    facts: dict = field(default_factory=dict)   # the [scenario] table

    @property
    def start_pose(self) -> tuple[float, float]:
        return (float(self.facts.get("theta1_0_rad", 0.0)), float(self.facts.get("theta2_0_rad", 0.0)))

    def model_plant(self):
        """The plant as the controller's model assumes it: the object of [scenario]."""
        return dataclasses.replace(self.plant, object_mass_kg=float(self.facts["object_mass_kg"]))

    def controller_parameters(self, mode: int | None = None) -> dict:
        """FMU parameters for a throw: the [controller] table, with the initial estimates from the
        nominal model where the table does not give them. (The FMU itself puts the planned release
        on the sample grid: [controller] release_on_grid, t_r_target.)"""
        from plant import rigid_parameters
        nominal = self.nominal_model.parameters(rigid_parameters(self.model_plant()))
        params = {name: nominal[rigid] for name, rigid in ESTIMATE_OF.items()}
        params.update(self.controller)
        if mode is not None:
            params["mode"] = mode
        return params

    def to_toml(self) -> str:
        """The complete settings as TOML, so a run can be repeated exactly."""
        tables = {"scenario": self.facts, "controller": self.controller,
                  "nominal_model": {"scale": self.nominal_model.scale, **self.nominal_model.factors},
                  "plant": dataclasses.asdict(self.plant),
                  "disturbance": dataclasses.asdict(self.disturbance),
                  "experiment": dataclasses.asdict(self.experiment)}
        lines = [f"# settings of this run (from {self.source})"]
        for table, values in tables.items():
            lines.append(f"\n[{table}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
        return "\n".join(lines) + "\n"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def _check_range(name, value, lo, hi, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{name} = {value!r} must be {kind} in [{lo}, {hi}]")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{name} = {value!r} is out of range [{lo}, {hi}]")


def _build(cls, table: dict, section: str):
    names = [f.name for f in dataclasses.fields(cls)]
    for key in table:
        if key not in names:
            raise ValueError(f"unknown key '{key}' in [{section}]; allowed: {', '.join(names)}")
    obj = cls(**table)
    if hasattr(obj, "validate"):
        obj.validate()
    return obj


def _merge(base: dict, user: dict, where: str) -> dict:
    out = {k: dict(v) for k, v in base.items()}
    for table, values in user.items():
        if table not in out:
            raise ValueError(f"unknown table [{table}] in {where}; allowed: {', '.join(out)}")
        if not isinstance(values, dict):
            raise ValueError(f"'{table}' in {where} must be a table [{table}]")
        out[table].update(values)
    return out


def check_controller_table(table: dict, model_description) -> None:
    """Unknown names, wrong types and values outside the FMU's declared min/max, before any throw."""
    params = {v.name: v for v in model_description.modelVariables if v.causality == "parameter"}
    for name, value in table.items():
        v = params.get(name)
        if v is None:
            raise ValueError(f"unknown key '{name}' in [controller]; allowed: {', '.join(params)}")
        if v.type == "Real":
            lo = float(v.min) if v.min is not None else -math.inf
            hi = float(v.max) if v.max is not None else math.inf
            _check_range(f"controller.{name} [{v.unit or '-'}]", value, lo, hi)
        elif v.type == "Integer":
            lo = int(v.min) if v.min is not None else -2**31
            hi = int(v.max) if v.max is not None else 2**31 - 1
            _check_range(f"controller.{name}", value, lo, hi, integer=True)
        elif v.type == "Boolean" and not isinstance(value, bool):
            raise ValueError(f"controller.{name} = {value!r} must be true or false")


def check_with_fmu(scenario: Scenario, fmu_path) -> None:
    """Initialise the controller FMU once per controller mode with the scenario's parameters, so
    that whatever the FMU refuses (non-positive gains, an infeasible plan, a torque limit the plan
    exceeds) is reported at configuration with the FMU's own message."""
    from fmpy import read_model_description
    from cosim.master import ControllerError, ControllerFMU
    check_controller_table(scenario.controller, read_model_description(str(fmu_path)))
    with ControllerFMU(fmu_path, instance_name="settings-check") as c:
        for mode in (0, 2):
            params = scenario.controller_parameters(mode)
            q0 = scenario.start_pose
            try:
                c.start_throw(params, (*q0, 0.0, 0.0))
            except (ControllerError, ValueError) as exc:
                raise ValueError(f"{scenario.source}: the controller refuses these settings (mode {mode}): {exc}") from None


def _apply_facts(data: dict, where: str) -> tuple[dict, dict]:
    """Hand each [scenario] fact to the controller table and the plant table; a copy given there
    with another value is refused, naming both. Returns (facts, plant table)."""
    facts = data["scenario"]
    for key in facts:
        if key not in FACTS:
            raise ValueError(f"unknown key '{key}' in [scenario] of {where}; allowed: {', '.join(FACTS)}")
    plant_table = dict(data["plant"])
    for key, (ctl_name, plant_name) in FACTS.items():
        value = facts[key]
        _check_range(f"scenario.{key}", value, -1e3, 1e3)
        for table, name, target in (("controller", ctl_name, data["controller"]),
                                    ("plant", plant_name, plant_table)):
            if name is None:
                continue
            if name in target and target[name] != value:
                raise ValueError(f"{where}: [{table}] {name} = {target[name]!r} contradicts [scenario] {key} = "
                                 f"{value!r}; the scenario's physical facts are written once: set [scenario] {key}")
            target[name] = value
    plant_table.setdefault("object_mass_kg", facts["object_mass_kg"])
    return facts, plant_table


def load_scenario(path: str | Path | None = None, model_description=None) -> Scenario:
    """The paper scenario, updated by the TOML file at `path` (if given), validated against the
    table layouts, the plant's ranges and (given `model_description`) the FMU's variable list."""
    from plant import Disturbance, PlantConfig

    with open(PAPER_TOML, "rb") as f:
        data = tomllib.load(f)
    source = "paper defaults"
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"scenario file not found: {path}")
        try:
            with open(path, "rb") as f:
                user = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: not valid TOML: {exc}") from None
        data = _merge(data, user, str(path))
        source = str(path)
    facts, plant_table = _apply_facts(data, source)
    nm = dict(data["nominal_model"])
    nominal = NominalModel(scale=nm.pop("scale", 0.8), factors=nm)
    scenario = Scenario(controller=dict(data["controller"]), nominal_model=nominal,
                        plant=_build(PlantConfig, plant_table, "plant"),
                        disturbance=_build(Disturbance, data["disturbance"], "disturbance"),
                        experiment=_build(ExperimentSettings, data["experiment"], "experiment"),
                        source=source, facts=facts)
    if model_description is not None:
        check_controller_table(scenario.controller, model_description)
    return scenario
