"""Scenario settings: one TOML file with the tables [scenario], [controller], [nominal_model],
[plant], [disturbance] and [experiment] (the layout is documented in cosim/data/paper.toml).

The defaults are the paper scenario (`cosim/data/paper.toml`); a user file only needs the keys it
changes. Every value is checked here, before any throw runs: unknown tables and keys, wrong types
(a TOML bool for a bool, an integer for an integer, a number for a number, a string for a path),
values outside their range. All errors of a file are reported at once (`SettingsError`).
"""
from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

PAPER_TOML = Path(__file__).with_name("data") / "paper.toml"
TABLES = ("scenario", "controller", "nominal_model", "plant", "disturbance", "experiment")

# [scenario] key -> (controller FMU parameter, plant.PlantConfig field, lower, upper bound): the
# physical facts written once and handed to both sides (None: that side has no copy)
FACTS = {
    "sample_period_s": ("Ts", "sample_period_s", 1e-4, 1.0),
    "link1_length_m": ("l1", "link1_length_m", 1e-3, 10.0),
    "link2_length_m": ("l2", "link2_length_m", 1e-3, 10.0),
    "gravity_m_per_s2": ("g", "gravity_m_per_s2", 0.1, 100.0),
    "mark_x_m": ("x_e", "target_x_m", -1e3, 1e3),
    "mark_y_m": ("y_e", "target_y_m", -1e3, 1e3),
    "theta1_0_rad": ("theta1_0", None, -10.0, 10.0),
    "theta2_0_rad": ("theta2_0", None, -10.0, 10.0),
    "object_mass_kg": (None, None, 1e-4, 10.0),
}
RIGID_NAMES = ("M11", "M12", "M22", "Mg1", "Mg2", "D1", "D2", "F1", "F2")
# FMU initial-estimate parameter -> the rigid-model parameter it estimates
ESTIMATE_OF = {"phi1_M12_0": "M12", "phi1_M11_0": "M11", "phi1_Mg1_0": "Mg1", "phi1_D1_0": "D1",
               "phi1_F1_0": "F1", "phi2_M12_0": "M12", "phi2_M22_0": "M22", "phi2_Mg2_0": "Mg2",
               "phi2_D2_0": "D2", "phi2_F2_0": "F2"}


MAX_ERRORS_SHOWN = 30        # problems a SettingsError's message lists (the count says how many more)
MAX_ERROR_CHARS = 2000       # characters of one problem in the message


class SettingsError(ValueError):
    """Settings that cannot be used; `errors` lists every problem found (each names the key, the
    value and what is allowed). The message lists at most MAX_ERRORS_SHOWN of them, each cut to
    MAX_ERROR_CHARS, so a file with a million bad keys gives a message of a few kilobytes."""

    def __init__(self, where: str, errors: list[str]):
        self.where, self.errors = _short_text(str(where), 300), list(errors)
        n = len(self.errors)
        shown = [_short_text(e, MAX_ERROR_CHARS) for e in self.errors[:MAX_ERRORS_SHOWN]]
        more = f"\n  ... and {n - len(shown)} more (fix these first)" if n > len(shown) else ""
        super().__init__(f"{self.where}: {n} error{'s' if n != 1 else ''} in the settings:\n  - "
                         + "\n  - ".join(shown) + more)


def _short_text(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[:limit - 30] + f" ... ({len(text)} characters)"


MAX_UNKNOWN_SHOWN = 10       # unknown keys named in one message (the count says how many)


def unknown_keys(keys, section: str, allowed) -> list[str]:
    """One message for all the unknown keys of a table: the first MAX_UNKNOWN_SHOWN of them (each
    cut short), how many there are, and the allowed names once."""
    keys = list(keys)
    if not keys:
        return []
    shown = ", ".join(_short(k, 60) for k in keys[:MAX_UNKNOWN_SHOWN])
    more = f" and {len(keys) - MAX_UNKNOWN_SHOWN} more" if len(keys) > MAX_UNKNOWN_SHOWN else ""
    return [f"unknown key{'s' if len(keys) > 1 else ''} {shown}{more} in {section}; allowed: {', '.join(allowed)}"]


# --- value checks ---------------------------------------------------------------------------------
def check_number(name: str, value, lo=-math.inf, hi=math.inf, *, integer=False, lo_open=False,
                 hi_open=False) -> str | None:
    """None if `value` is a number (an int when `integer`; never a bool or a string) in the range,
    else the error message naming it."""
    lo_s, hi_s = ("(" if lo_open else "["), (")" if hi_open else "]")
    rng = f"{lo_s}{_bound(lo)}, {_bound(hi)}{hi_s}"
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        return f"{name} = {_short(value)} must be {kind} in {rng} (got {type(value).__name__})"
    if not math.isfinite(value):
        return f"{name} = {value!r} must be finite, in {rng}"
    if value < lo or value > hi or (lo_open and value == lo) or (hi_open and value == hi):
        return f"{name} = {_short(value)} is out of range {rng}"
    return None


def _bound(x) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def check_bool(name: str, value) -> str | None:
    if not isinstance(value, bool):
        return f"{name} = {_short(value)} must be true or false (a TOML boolean, not {type(value).__name__})"
    return None


def check_string(name: str, value, max_len: int = 4096) -> str | None:
    if not isinstance(value, str) or not value or len(value) > max_len or "\0" in value:
        return f"{name} = {_short(value)} must be a non-empty string of at most {max_len} characters"
    return None


def raise_if(errors: list[str], where: str) -> None:
    """SettingsError listing `errors`, if there are any."""
    if errors:
        raise SettingsError(where, errors)


# --- the tables -----------------------------------------------------------------------------------
MAX_SEEDS = 256     # seeds of one experiment (each runs every controller's series)


@dataclass
class ExperimentSettings:
    """How throws are run and where results go."""
    n_throws: int = 10            # throws per controller
    seed: int = 1                 # seed of the plant's disturbance model
    t_max: float = 2.0            # s, a throw stops at the latest here
    out: str = "runs/paper"       # output folder (relative to the working directory)
    seeds: list = field(default_factory=list)   # several seeds, each a realisation of the experiment
                                  # (empty: `seed` alone)

    @property
    def seed_list(self) -> list[int]:
        """The seeds the experiment runs: `seeds`, or [seed]."""
        return list(self.seeds) if self.seeds else [self.seed]

    def errors(self) -> list[str]:
        found = [check_number("experiment.n_throws", self.n_throws, 1, 10000, integer=True),
                 check_number("experiment.seed", self.seed, 0, 2**63 - 1, integer=True),
                 check_number("experiment.t_max", self.t_max, 0.1, 60.0),
                 check_string("experiment.out", self.out)]
        if not isinstance(self.seeds, (list, tuple)) or len(self.seeds) > MAX_SEEDS:
            found.append(f"experiment.seeds = {_short(self.seeds)} must be a list of at most {MAX_SEEDS} seeds")
        else:
            found += [check_number(f"experiment.seeds[{i}]", v, 0, 2**63 - 1, integer=True)
                      for i, v in enumerate(self.seeds)]
            if len(set(v for v in self.seeds if isinstance(v, int))) < len(self.seeds):
                found.append(f"experiment.seeds = {_short(self.seeds)} repeats a seed; each seed once")
        return [e for e in found if e]

    def __post_init__(self):
        raise_if(self.errors(), "[experiment]")


def parse_seeds(spec, option: str = "--seeds") -> list[int]:
    """Seeds from a list of integers or a text: "1-8", "1,3,5", "1-4,7" (ranges include both ends).
    ValueError naming the option, the value and what is allowed."""
    allowed = f"allowed: integers in [0, {2**63 - 1}], ranges a-b and lists a,b,c, at most {MAX_SEEDS} seeds"
    if isinstance(spec, (list, tuple)):
        seeds = list(spec)
    elif isinstance(spec, str) and spec.strip() and len(spec) <= 10_000:
        seeds = []
        for part in spec.split(","):
            a, sep, b = part.strip().partition("-")
            try:
                lo, hi = int(a), int(b) if sep else int(a)
            except ValueError:
                raise ValueError(f"{option} {_short(spec)}: {part.strip()!r} is not a seed or a range a-b; "
                                 f"{allowed}") from None
            if hi < lo or hi - lo >= MAX_SEEDS:
                raise ValueError(f"{option} {_short(spec)}: the range {lo}-{hi} is empty or longer than {MAX_SEEDS}; "
                                 f"{allowed}")
            seeds.extend(range(lo, hi + 1))
    else:
        raise ValueError(f"{option} {_short(spec)}: {allowed}")
    bad = [v for v in seeds if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 2**63 - 1]
    if bad or not seeds or len(seeds) > MAX_SEEDS or len(set(seeds)) < len(seeds):
        raise ValueError(f"{option} {_short(spec)}: {len(seeds)} seeds"
                         + (f", {_short(bad[0])} not allowed" if bad else "")
                         + (", a seed repeated" if len(set(map(repr, seeds))) < len(seeds) else "") + f"; {allowed}")
    return seeds


def _short(value, limit: int = 80) -> str:
    """repr of a value, cut to `limit` characters (a message never echoes a huge value whole)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 12] + f"... ({len(text)} characters)"


@dataclass
class NominalModel:
    """The nominal model (the nominal compensator's parameters and the proposed controller's
    initial estimates) as factors on the plant's true rigid parameters: `scale` for all nine,
    or one factor per parameter name (M11, M12, M22, Mg1, Mg2, D1, D2, F1, F2)."""
    scale: float = 0.8
    factors: dict = field(default_factory=dict)

    def errors(self) -> list[str]:
        found = [check_number("nominal_model.scale", self.scale, 0.1, 10.0)]
        found += unknown_keys([k for k in self.factors if k not in RIGID_NAMES], "[nominal_model]",
                              ("scale", *RIGID_NAMES))
        for name, value in self.factors.items():
            if name in RIGID_NAMES:
                found.append(check_number(f"nominal_model.{name}", value, 0.0, 10.0))
        return [e for e in found if e]

    def __post_init__(self):
        raise_if(self.errors(), "[nominal_model]")

    def parameters(self, true_rigid: dict) -> dict:
        return {k: true_rigid[k] * self.factors.get(k, self.scale) for k in RIGID_NAMES}


@dataclass
class Scenario:
    facts: dict                   # the [scenario] table (FACTS keys)
    controller: dict              # FMU parameters by name (the [controller] table)
    nominal_model: NominalModel
    plant: object                 # plant.PlantConfig
    disturbance: object           # plant.Disturbance
    experiment: ExperimentSettings
    source: str = "paper defaults"

    @property
    def start_pose(self) -> tuple[float, float]:
        return (float(self.facts["theta1_0_rad"]), float(self.facts["theta2_0_rad"]))

    def model_plant(self):
        """The plant as the controller's model assumes it: the object of [scenario]."""
        return dataclasses.replace(self.plant, object_mass_kg=float(self.facts["object_mass_kg"]))

    def nominal_estimates(self) -> dict:
        """The initial estimates phi*_0 of the nominal model (FMU parameter names)."""
        from plant import rigid_parameters
        nominal = self.nominal_model.parameters(rigid_parameters(self.model_plant()))
        return {name: nominal[rigid] for name, rigid in ESTIMATE_OF.items()}

    def controller_parameters(self, overrides: dict | int | None = None) -> dict:
        """FMU parameters for a throw: the [scenario] facts, the initial estimates of the nominal
        model, the [controller] table, then `overrides` (a controller preset, carried estimates;
        an int is shorthand for {"mode": int}). The FMU itself puts the planned release on the
        sample grid ([controller] release_on_grid, t_r_target). The nominal estimates phi*_nom
        of the robust law are the initial estimates before `overrides` (unless [controller]
        gives them), so carried estimates leave its bounds where they are."""
        params = {ctl: self.facts[key] for key, (ctl, _, _, _) in FACTS.items() if ctl}
        params.update(self.nominal_estimates())
        params.update(self.controller)
        for name in ESTIMATE_OF:
            params.setdefault(name[:-2] + "_nom", params[name])
        params.update({"mode": overrides} if isinstance(overrides, int) else (overrides or {}))
        return params

    def tables(self) -> dict:
        """The complete settings as TOML tables (what `to_toml` writes)."""
        plant = {k: v for k, v in dataclasses.asdict(self.plant).items()
                 if k not in {p for _, p, _, _ in FACTS.values() if p}}
        return {"scenario": dict(self.facts), "controller": dict(self.controller),
                "nominal_model": {"scale": self.nominal_model.scale, **self.nominal_model.factors},
                "plant": plant, "disturbance": dataclasses.asdict(self.disturbance),
                "experiment": {k: v for k, v in dataclasses.asdict(self.experiment).items()
                               if k != "seeds" or v}}

    def to_toml(self) -> str:
        """The complete settings as TOML, so a run can be repeated exactly."""
        import tomli_w
        return f"# settings of this run (from {self.source})\n\n" + tomli_w.dumps(self.tables())


def check_controller_table(table: dict, model_description, where: str = "controller") -> list[str]:
    """Unknown names, wrong types (a Real takes a number, an Integer an int, never a float, a bool
    or a text, a Boolean a bool) and values outside the FMU's declared min/max. `where` names the
    table in the messages ([controller] of a file, or the `parameters` of a call)."""
    params = {v.name: v for v in model_description.modelVariables if v.causality == "parameter"}
    section = f"[{where}]" if where == "controller" else where
    found = unknown_keys([k for k in table if k not in params], section, params)
    for name, value in table.items():
        v = params.get(name)
        if v is None:
            continue
        elif v.type in ("Real", "Float64"):
            lo = float(v.min) if v.min is not None else -math.inf
            hi = float(v.max) if v.max is not None else math.inf
            found.append(check_number(f"{where}.{name} [{v.unit or '-'}]", value, lo, hi))
        elif v.type in ("Integer", "Int32"):
            lo = int(v.min) if v.min is not None else -2**31
            hi = int(v.max) if v.max is not None else 2**31 - 1
            found.append(check_number(f"{where}.{name}", value, lo, hi, integer=True))
        elif v.type == "Boolean":
            found.append(check_bool(f"{where}.{name}", value))
    return [e for e in found if e]


# --- loading --------------------------------------------------------------------------------------
MAX_SETTINGS_BYTES = 16 * 2**20     # a settings or campaign file is at most 16 MiB


def settings_file(path, what: str = "settings file") -> Path:
    """`path` as a regular file to read settings from; FileNotFoundError / ValueError saying what
    it is instead (missing, a folder, a device such as /dev/null, too large)."""
    import stat
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} not found: {path}") from None
    except OSError as exc:
        raise ValueError(f"{what} {path}: cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ValueError(f"{what} {path} is a folder; give a TOML file")
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{what} {path} is not a regular file (a device, a pipe or a socket); give a TOML file")
    if st.st_size > MAX_SETTINGS_BYTES:
        raise ValueError(f"{what} {path} has {st.st_size} bytes; a settings file is at most {MAX_SETTINGS_BYTES} "
                         "bytes")
    return path


def read_toml(path: Path) -> dict:
    """The tables of a TOML file; SettingsError naming the file when it is not valid TOML (or not
    UTF-8 text) or cannot be read."""
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_SETTINGS_BYTES + 1)
    except OSError as exc:
        raise SettingsError(str(path), [f"cannot read the file: {exc.strerror or exc}"]) from None
    if len(data) > MAX_SETTINGS_BYTES:
        raise SettingsError(str(path), [f"the file has more than {MAX_SETTINGS_BYTES} bytes; a settings file is "
                                        f"at most that"])
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SettingsError(str(path), [f"not valid TOML: the file is not UTF-8 text (byte 0x{data[exc.start]:02x} "
                                        f"at offset {exc.start}); TOML files are UTF-8"]) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(str(path), [f"not valid TOML: {exc}"]) from None


def _merge(base: dict, user: dict, errors: list[str]) -> dict:
    out = {k: dict(v) for k, v in base.items()}
    if not isinstance(user, dict):
        errors.append(f"the settings must be tables ({', '.join(out)}), not {type(user).__name__}")
        return out
    tables, keys = [], []
    for table, values in user.items():
        if table in out and isinstance(values, dict):
            out[table].update(values)
        elif table in out:
            errors.append(f"'{table}' must be a table [{table}], not {type(values).__name__} ({table} = "
                          f"{_short(values)})")
        elif isinstance(values, dict):
            tables.append(table)
        else:
            keys.append(table)
    if tables:
        shown = ", ".join(f"[{_short_text(str(t), 60)}]" for t in tables[:MAX_UNKNOWN_SHOWN])
        more = f" and {len(tables) - MAX_UNKNOWN_SHOWN} more" if len(tables) > MAX_UNKNOWN_SHOWN else ""
        errors.append(f"unknown table{'s' if len(tables) > 1 else ''} {shown}{more}; allowed: {', '.join(out)}")
    if keys:
        shown = ", ".join(f"{_short_text(str(k), 60)} = {_short(user[k], 40)}" for k in keys[:MAX_UNKNOWN_SHOWN])
        more = f" and {len(keys) - MAX_UNKNOWN_SHOWN} more" if len(keys) > MAX_UNKNOWN_SHOWN else ""
        errors.append(f"key{'s' if len(keys) > 1 else ''} outside any table: {shown}{more}; every setting belongs "
                      f"in one of the tables {', '.join(f'[{t}]' for t in out)}")
    return out


def _apply_facts(data: dict, errors: list[str]) -> tuple[dict, dict]:
    """Hand each [scenario] fact to the controller table and the plant table; a copy given there
    with another value is refused, naming both. Returns (facts, plant table)."""
    facts = data["scenario"]
    errors.extend(unknown_keys([k for k in facts if k not in FACTS], "[scenario]", FACTS))
    plant_table = dict(data["plant"])
    for key, (ctl_name, plant_name, lo, hi) in FACTS.items():
        value = facts.get(key)
        problem = check_number(f"scenario.{key}", value, lo, hi)
        if problem:
            errors.append(problem)
            continue
        for table, name, target in (("controller", ctl_name, data["controller"]), ("plant", plant_name, plant_table)):
            if name is None:
                continue
            if name in target and target[name] != value:
                errors.append(f"[{table}] {name} = {_short(target[name])} contradicts [scenario] {key} = {value!r}; "
                              f"the scenario's physical facts are written once: set [scenario] {key}")
            target.pop(name, None)
            if table == "plant":
                target[name] = value
    if "object_mass_kg" not in plant_table and "object_mass_kg" in facts:
        plant_table["object_mass_kg"] = facts["object_mass_kg"]
    return facts, plant_table


def _component(cls, table: dict, section: str, errors: list[str]):
    """Build a plant-side dataclass from its table, collecting its errors."""
    names = [f.name for f in dataclasses.fields(cls)]
    errors.extend(unknown_keys([k for k in table if k not in names], f"[{section}]", names))
    known = {k: v for k, v in table.items() if k in names}
    try:
        if hasattr(cls, "from_dict"):
            obj = cls.from_dict(known)
        else:
            obj = cls(**known)
        if hasattr(obj, "validate"):
            obj.validate()
        return obj
    except ValueError as exc:
        sub = getattr(exc, "errors", None)
        errors.extend(f"[{section}] {e}" for e in sub) if isinstance(sub, list) else errors.append(f"[{section}] {exc}")
    except TypeError as exc:
        errors.append(f"[{section}] {exc}")
    return None


def load_scenario(path: str | Path | None = None, model_description=None, *, overrides: dict | None = None) -> Scenario:
    """The paper scenario, updated by the TOML file at `path` (if given) and then by `overrides`
    (tables of keys, as in the file), validated: table layouts, types, ranges, the plant's own
    checks and (given `model_description`) the FMU's variable list. Raises SettingsError listing
    every problem at once."""
    from plant import Disturbance, PlantConfig

    data = read_toml(PAPER_TOML)
    source = "paper defaults"
    errors: list[str] = []
    if path is not None:
        path = settings_file(path, "scenario file")
        data = _merge(data, read_toml(path), errors)
        source = str(path)
    if overrides:
        data = _merge(data, overrides, errors)
    facts, plant_table = _apply_facts(data, errors)
    nm = dict(data["nominal_model"])
    nominal = NominalModel.__new__(NominalModel)
    nominal.scale, nominal.factors = nm.pop("scale", 0.8), nm
    errors.extend(nominal.errors())
    exp = dict(data["experiment"])
    fields_exp = [f.name for f in dataclasses.fields(ExperimentSettings)]
    errors.extend(unknown_keys([k for k in exp if k not in fields_exp], "[experiment]", fields_exp))
    experiment = ExperimentSettings.__new__(ExperimentSettings)
    for f in dataclasses.fields(ExperimentSettings):
        default = f.default_factory() if f.default is dataclasses.MISSING else f.default
        setattr(experiment, f.name, exp.get(f.name, default))
    errors.extend(experiment.errors())
    plant = _component(PlantConfig, plant_table, "plant", errors)
    disturbance = _component(Disturbance, data["disturbance"], "disturbance", errors)
    if model_description is not None:
        errors.extend(check_controller_table(data["controller"], model_description))
    raise_if(errors, source)
    return Scenario(facts=facts, controller=dict(data["controller"]), nominal_model=nominal, plant=plant,
                    disturbance=disturbance, experiment=experiment, source=source)


# --- the paper scenario's defaults for the planner and the design maps ---------------------------
@functools.lru_cache(maxsize=1)
def _paper_tables() -> dict:
    with open(PAPER_TOML, "rb") as f:
        return tomllib.load(f)


def paper_design() -> dict:
    """Mark, arm, gravity, start pose, sample period, release point and timing of the paper scenario
    (cosim.trajectory keyword names)."""
    s, c = _paper_tables()["scenario"], _paper_tables()["controller"]
    return {"x_e": s["mark_x_m"], "y_e": s["mark_y_m"], "l1": s["link1_length_m"], "l2": s["link2_length_m"],
            "g": s["gravity_m_per_s2"], "theta0": (s["theta1_0_rad"], s["theta2_0_rad"]),
            "Ts": s["sample_period_s"], "x_r": c["x_r"], "y_r": c["y_r"], "t_t": c["t_t"], "t_c": c["t_c"]}


@functools.lru_cache(maxsize=1)
def paper_nominal_phi() -> tuple:
    """The paper scenario's nominal rigid model in the planner's order
    a = [M12 M11 Mg1 D1 F1 M22 Mg2 D2 F2] (the nominal compensator's parameters)."""
    e = load_scenario().nominal_estimates()
    return tuple(float(e[k]) for k in ("phi1_M12_0", "phi1_M11_0", "phi1_Mg1_0", "phi1_D1_0", "phi1_F1_0",
                                       "phi2_M22_0", "phi2_Mg2_0", "phi2_D2_0", "phi2_F2_0"))


@functools.lru_cache(maxsize=1)
def controller_defaults() -> dict:
    """The controller FMU's parameter start values by name, from its variable table
    (controller_fmu_src/variables.py)."""
    from controller_fmu_src.variables import load
    return {v.name: v.start for v in load() if v.causality == "parameter"}
