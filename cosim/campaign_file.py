"""The campaign file (`cosim campaign --config F`): its [campaign] table parsed and checked, the
points of its grid or sample, the complete settings of each point.

A campaign file is a scenario file (every table and key the other commands accept, same meaning)
plus a [campaign] table:

    [campaign]
    controllers = ["nominal", "proposed"]   # controller presets (cosim.presets)
    throws_per_point = 10                   # estimates carried from throw to throw within a point
    seed = 1                                # every point gets its own seed from this one
    traces = false                          # keep one trace CSV per throw
    [campaign.grid]                         # all combinations of these values ...
    "plant.belt_stiffness_Nm_per_rad" = [150.0, 400.0, 1000.0]
    "nominal_model.scale" = [0.6, 0.8]
    # ... or Monte-Carlo samples instead of a grid:
    # [campaign.sample]
    # n = 200
    # "plant.object_mass_kg" = {dist = "uniform", low = 0.01, high = 0.1}
    # "disturbance.latency_mean_s" = {dist = "normal", mean = 0.002, sd = 0.0005}

Keys are dotted scenario keys `table.key` (tables scenario, controller, nominal_model, plant,
disturbance). Distributions: uniform(low, high), loguniform(low, high), normal(mean, sd),
choice(values), integers(low, high) (both ends included). Every point's settings are checked
before the first throw. Results (a cosim.store run folder, written by cosim.campaign): results.parquet (one row per throw, a
column per varied key named by the dotted key), campaign.toml (the complete settings),
summary.csv (per point and controller), and for a 1- or 2-key grid a figure per quantity.
"""
from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.presets import PRESETS
from cosim.scenario import (_short, check_bool, check_number, load_scenario, read_toml, settings_file, SettingsError,
                            TABLES, unknown_keys)
from cosim.tasks import Series

CAMPAIGN_KEYS = ("controllers", "throws_per_point", "seed", "traces", "grid", "sample")
DISTRIBUTIONS = {"uniform": ("low", "high"), "loguniform": ("low", "high"), "normal": ("mean", "sd"),
                 "choice": ("values",), "integers": ("low", "high")}
MAX_POINTS = 100_000
MAX_THROWS = 2_000_000


@dataclass
class CampaignSpec:
    controllers: list
    throws_per_point: int
    seed: int
    traces: bool
    keys: list                       # the varied dotted keys, in order
    points: list                     # one dict (key -> value) per point
    kind: str                        # "grid" or "sample"
    table: dict = field(default_factory=dict)   # the [campaign] table as given

    @property
    def n_throws(self) -> int:
        return len(self.points) * len(self.controllers) * self.throws_per_point


def point_seed(seed: int, point: int) -> int:
    """The deterministic seed of a point (independent of workers, order and engine)."""
    a, b = np.random.SeedSequence([seed, point]).generate_state(2, np.uint32)
    return int((int(a) << 31) ^ int(b)) & (2**63 - 1)


def _check_key(key, errors) -> bool:
    if not isinstance(key, str) or key.count(".") != 1:
        errors.append(f"campaign key {_short(key)} must be a dotted scenario key 'table.key' (e.g. "
                      "\"plant.belt_stiffness_Nm_per_rad\")")
        return False
    table = key.split(".")[0]
    if table not in TABLES or table == "experiment":
        errors.append(f"campaign key {_short(key)}: unknown table [{_short(table, 60)[1:-1]}]; allowed: "
                      f"{', '.join(t for t in TABLES if t != 'experiment')}")
        return False
    return True


def _grid(grid, errors) -> tuple[list, list]:
    keys, lists = [], []
    if not isinstance(grid, dict) or not grid:
        errors.append("[campaign.grid] must map at least one dotted key to a list of values")
        return [], []
    for key, values in grid.items():
        if not _check_key(key, errors):
            continue
        if not isinstance(values, list) or not values:
            errors.append(f"[campaign.grid] {_short(key)} = {_short(values)} must be a non-empty list of values")
            continue
        keys.append(key)
        lists.append(values)
    n = math.prod(len(v) for v in lists) if lists else 0
    if n > MAX_POINTS:
        errors.append(f"[campaign.grid] has {n} points; at most {MAX_POINTS}")
        return keys, []
    return keys, [dict(zip(keys, combo)) for combo in itertools.product(*lists)]


def _draw(key, spec, n, rng, errors):
    if not isinstance(spec, dict) or "dist" not in spec:
        errors.append(f"[campaign.sample] {_short(key)} = {_short(spec)} must be a table {{dist = \"...\", ...}}; "
                      f"distributions: {', '.join(DISTRIBUTIONS)}")
        return None
    dist = spec["dist"]
    if dist not in DISTRIBUTIONS:
        errors.append(f"[campaign.sample] {_short(key)}: unknown distribution {_short(dist)}; allowed: {', '.join(DISTRIBUTIONS)}")
        return None
    need = DISTRIBUTIONS[dist]
    extra = set(spec) - set(need) - {"dist"}
    missing = [p for p in need if p not in spec]
    if extra or missing:
        errors.append(f"[campaign.sample] {_short(key)}: {dist} takes exactly {', '.join(need)}"
                      + (f"; missing {', '.join(missing)}" if missing else "")
                      + (f"; unknown {', '.join(sorted(extra))}" if extra else ""))
        return None
    if dist == "choice":
        vals = spec["values"]
        if not isinstance(vals, list) or not vals:
            errors.append(f"[campaign.sample] {_short(key)}: choice values must be a non-empty list")
            return None
        return [vals[i] for i in rng.integers(0, len(vals), size=n)]
    a, b = spec[need[0]], spec[need[1]]
    bad = [e for e in (check_number(f"[campaign.sample] {key}.{need[0]}", a, -1e12, 1e12,
                                    integer=dist == "integers"),
                       check_number(f"[campaign.sample] {key}.{need[1]}", b, -1e12, 1e12,
                                    integer=dist == "integers")) if e]
    if not bad and dist in ("uniform", "loguniform", "integers") and not a < b + (dist == "integers"):
        bad.append(f"[campaign.sample] {_short(key)}: {dist} needs low < high, got {a}, {b}")
    if not bad and dist == "loguniform" and not a > 0:
        bad.append(f"[campaign.sample] {_short(key)}: loguniform needs low > 0, got {a}")
    if not bad and dist == "normal" and not b >= 0:
        bad.append(f"[campaign.sample] {_short(key)}: normal needs sd >= 0, got {b}")
    if bad:
        errors.extend(bad)
        return None
    if dist == "uniform":
        return [float(x) for x in rng.uniform(a, b, size=n)]
    if dist == "loguniform":
        return [float(x) for x in np.exp(rng.uniform(math.log(a), math.log(b), size=n))]
    if dist == "normal":
        return [float(x) for x in rng.normal(a, b, size=n)]
    return [int(x) for x in rng.integers(a, b + 1, size=n)]


def _sample(sample, seed, errors) -> tuple[list, list]:
    if not isinstance(sample, dict):
        errors.append("[campaign.sample] must be a table with n and one entry per dotted key")
        return [], []
    n = sample.get("n")
    problem = check_number("[campaign.sample] n", n, 1, MAX_POINTS, integer=True)
    if problem:
        errors.append(problem)
        return [], []
    keys = [k for k in sample if k != "n"]
    if not keys:
        errors.append("[campaign.sample] must give at least one dotted key besides n")
    rng = np.random.default_rng([seed, 0x53414D50])   # the draws: fixed by the campaign seed
    columns = {}
    for key in keys:
        if _check_key(key, errors):
            values = _draw(key, sample[key], n, rng, errors)
            if values is not None:
                columns[key] = values
    if len(columns) != len(keys):
        return keys, []
    return keys, [{k: columns[k][i] for k in keys} for i in range(n)]


def parse_campaign(table, errors) -> CampaignSpec | None:
    if not isinstance(table, dict):
        errors.append("[campaign] must be a table")
        return None
    errors.extend(unknown_keys([k for k in table if k not in CAMPAIGN_KEYS], "[campaign]", CAMPAIGN_KEYS))
    controllers = table.get("controllers", ["nominal", "proposed"])
    if not isinstance(controllers, list) or not controllers:
        errors.append(f"[campaign] controllers = {_short(controllers)} must be a non-empty list; "
                      f"allowed names: {', '.join(PRESETS)}")
        controllers = []
    else:
        for c in controllers:
            if c not in PRESETS:
                errors.append(f"[campaign] controllers: unknown controller {_short(c)}; allowed: {', '.join(PRESETS)}")
        if len(set(controllers)) != len(controllers):
            errors.append(f"[campaign] controllers = {_short(controllers)} lists a controller twice")
    tpp = table.get("throws_per_point", 10)
    seed = table.get("seed", 1)
    traces = table.get("traces", False)
    errors.extend(e for e in (check_number("[campaign] throws_per_point", tpp, 1, 10_000, integer=True),
                              check_number("[campaign] seed", seed, 0, 2**63 - 1, integer=True),
                              check_bool("[campaign] traces", traces)) if e)
    has_grid, has_sample = "grid" in table, "sample" in table
    if has_grid == has_sample:
        errors.append("[campaign] needs exactly one of [campaign.grid] and [campaign.sample]")
        return None
    if has_grid:
        keys, points = _grid(table["grid"], errors)
    else:
        keys, points = _sample(table["sample"], seed if isinstance(seed, int) else 0, errors)
    spec = CampaignSpec(list(controllers), tpp, seed, traces, keys, points, "grid" if has_grid else "sample", table)
    if not errors and spec.n_throws > MAX_THROWS:
        errors.append(f"the campaign has {spec.n_throws} throws; at most {MAX_THROWS}")
    return spec


def point_tables(base: dict, values: dict) -> dict:
    """The complete scenario tables of one point: the base tables with the point's values set."""
    tables = copy.deepcopy(base)
    for key, value in values.items():
        table, name = key.split(".")
        tables.setdefault(table, {})[name] = value
    return tables


def load_campaign(path, fmu_path: Path):
    """The campaign file as (spec, base scenario, per-point tables), every point checked."""
    from fmpy import read_model_description
    path = settings_file(path, "campaign file")
    data = read_toml(path)
    errors: list[str] = []
    spec = parse_campaign(data.pop("campaign", None), errors) if "campaign" in data else None
    if spec is None and not errors:
        errors.append("the file has no [campaign] table")
    md = read_model_description(str(fmu_path))
    base = None
    try:
        base = load_scenario(overrides=data, model_description=md)
        base.source = str(path)
    except SettingsError as exc:
        errors.extend(exc.errors)
    if errors:
        raise SettingsError(str(path), errors)
    tables = base.tables()
    per_point = []
    for i, values in enumerate(spec.points):
        t = point_tables(tables, values)
        try:
            load_scenario(overrides=t, model_description=md)
        except SettingsError as exc:
            errors.extend(f"point {i} ({_describe(values)}): {e}" for e in exc.errors)
            if len(errors) > 50:
                break
        per_point.append(t)
    if errors:
        raise SettingsError(str(path), errors)
    return spec, base, per_point


def _describe(values: dict) -> str:
    return ", ".join(f"{k} = {_short(v)}" for k, v in values.items())


def campaign_toml(spec: CampaignSpec, base) -> str:
    """The complete settings of a campaign, so that it can be run again from this text alone: every
    scenario table, [experiment] with what a campaign takes from it (t_max; n_throws, seed, seeds
    and out are the experiment's own) and the [campaign] table."""
    import tomli_w
    tables = base.tables()
    tables["experiment"] = {"t_max": base.experiment.t_max}
    tables["campaign"] = spec.table
    return f"# the complete settings of this campaign (from {base.source})\n\n" + tomli_w.dumps(tables)


def campaign_series(spec: CampaignSpec) -> list[Series]:
    return [Series(point=i, controller=c, preset=dict(PRESETS[c]), seed=point_seed(spec.seed, i),
                          n_throws=spec.throws_per_point, values=dict(values), record=spec.traces)
            for i, values in enumerate(spec.points) for c in spec.controllers]
