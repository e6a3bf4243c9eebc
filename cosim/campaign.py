"""Campaigns: many throws over plants, disturbances and designs (`cosim campaign`).

A campaign file is a scenario file (every table and key the other commands accept, same meaning)
plus a [campaign] table:

    [campaign]
    controllers = ["nominal", "proposed"]   # controller presets (cosim.runner.PRESETS)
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
before the first throw. Results (cosim.runs folder): results.parquet (one row per throw, a
column per varied key named by the dotted key), campaign.toml (the complete settings),
summary.csv (per point and controller), and for a 1- or 2-key grid a figure per quantity.
"""
from __future__ import annotations

import copy
import csv
import io
import itertools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim import runner
from cosim.runs import RunFolder, write_text
from cosim.scenario import TABLES, SettingsError, check_bool, check_number, load_scenario, read_toml

CAMPAIGN_KEYS = ("controllers", "throws_per_point", "seed", "traces", "grid", "sample")
DISTRIBUTIONS = {"uniform": ("low", "high"), "loguniform": ("low", "high"), "normal": ("mean", "sd"),
                 "choice": ("values",), "integers": ("low", "high")}
MAX_POINTS = 100_000
MAX_THROWS = 2_000_000
WITHIN_M = 0.05          # "share within 5 cm"
OUTPUTS = ("results.parquet", "summary.csv", "figures", "traces", "report.html")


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
        errors.append(f"campaign key {key!r} must be a dotted scenario key 'table.key' (e.g. "
                      "\"plant.belt_stiffness_Nm_per_rad\")")
        return False
    table = key.split(".")[0]
    if table not in TABLES or table == "experiment":
        errors.append(f"campaign key {key!r}: unknown table [{table}]; allowed: "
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
            errors.append(f"[campaign.grid] {key!r} = {values!r} must be a non-empty list of values")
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
        errors.append(f"[campaign.sample] {key!r} = {spec!r} must be a table {{dist = \"...\", ...}}; "
                      f"distributions: {', '.join(DISTRIBUTIONS)}")
        return None
    dist = spec["dist"]
    if dist not in DISTRIBUTIONS:
        errors.append(f"[campaign.sample] {key!r}: unknown distribution {dist!r}; allowed: {', '.join(DISTRIBUTIONS)}")
        return None
    need = DISTRIBUTIONS[dist]
    extra = set(spec) - set(need) - {"dist"}
    missing = [p for p in need if p not in spec]
    if extra or missing:
        errors.append(f"[campaign.sample] {key!r}: {dist} takes exactly {', '.join(need)}"
                      + (f"; missing {', '.join(missing)}" if missing else "")
                      + (f"; unknown {', '.join(sorted(extra))}" if extra else ""))
        return None
    if dist == "choice":
        vals = spec["values"]
        if not isinstance(vals, list) or not vals:
            errors.append(f"[campaign.sample] {key!r}: choice values must be a non-empty list")
            return None
        return [vals[i] for i in rng.integers(0, len(vals), size=n)]
    a, b = spec[need[0]], spec[need[1]]
    bad = [e for e in (check_number(f"[campaign.sample] {key}.{need[0]}", a, -1e12, 1e12,
                                    integer=dist == "integers"),
                       check_number(f"[campaign.sample] {key}.{need[1]}", b, -1e12, 1e12,
                                    integer=dist == "integers")) if e]
    if not bad and dist in ("uniform", "loguniform", "integers") and not a < b + (dist == "integers"):
        bad.append(f"[campaign.sample] {key!r}: {dist} needs low < high, got {a}, {b}")
    if not bad and dist == "loguniform" and not a > 0:
        bad.append(f"[campaign.sample] {key!r}: loguniform needs low > 0, got {a}")
    if not bad and dist == "normal" and not b >= 0:
        bad.append(f"[campaign.sample] {key!r}: normal needs sd >= 0, got {b}")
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
    for key in table:
        if key not in CAMPAIGN_KEYS:
            errors.append(f"unknown key '{key}' in [campaign]; allowed: {', '.join(CAMPAIGN_KEYS)}")
    controllers = table.get("controllers", ["nominal", "proposed"])
    if not isinstance(controllers, list) or not controllers:
        errors.append(f"[campaign] controllers = {controllers!r} must be a non-empty list; "
                      f"allowed names: {', '.join(runner.PRESETS)}")
        controllers = []
    else:
        for c in controllers:
            if c not in runner.PRESETS:
                errors.append(f"[campaign] controllers: unknown controller {c!r}; allowed: {', '.join(runner.PRESETS)}")
        if len(set(controllers)) != len(controllers):
            errors.append(f"[campaign] controllers = {controllers!r} lists a controller twice")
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
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"campaign file not found: {path}")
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
    return ", ".join(f"{k} = {v!r}" for k, v in values.items())


def campaign_toml(spec: CampaignSpec, base) -> str:
    import tomli_w
    tables = base.tables()
    tables.pop("experiment", None)
    tables["campaign"] = spec.table
    return f"# the complete settings of this campaign (from {base.source})\n\n" + tomli_w.dumps(tables)


# --- summary and figures ---------------------------------------------------------------------------
SUMMARY_FIELDS = ("point", "controller", "throws", "hits", "refused", "mean_m", "std_m", "mean_abs_m",
                  "share_within_5cm")


def summarise(rows, spec: CampaignSpec) -> list[dict]:
    """Per point and controller: mean and sample std of the signed error, mean |e|, the share of
    throws within 5 cm (a throw that misses the plane or is refused counts as outside)."""
    by = {}
    for r in rows:
        by.setdefault((r["point"], r["controller"]), []).append(r)
    out = []
    for i, values in enumerate(spec.points):
        for c in spec.controllers:
            rs = by.get((i, c), [])
            e = np.array([r["target_error_m"] for r in rs], dtype=float)
            ok = e[np.isfinite(e)]
            out.append({"point": i, "controller": c, **values, "throws": len(rs),
                        "hits": int(np.isfinite(e).sum()),
                        "refused": sum(1 for r in rs if r["flight_status"] == "refused"),
                        "mean_m": float(ok.mean()) if len(ok) else math.nan,
                        "std_m": float(ok.std(ddof=1)) if len(ok) > 1 else (0.0 if len(ok) else math.nan),
                        "mean_abs_m": float(np.abs(ok).mean()) if len(ok) else math.nan,
                        "share_within_5cm": float(np.mean(np.abs(np.nan_to_num(e, nan=np.inf)) <= WITHIN_M))
                        if len(rs) else math.nan})
    return out


def summary_csv(summary: list[dict], spec: CampaignSpec) -> str:
    buf = io.StringIO()
    fields = ["point", "controller", *spec.keys, *SUMMARY_FIELDS[2:]]
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for s in summary:
        w.writerow({k: s.get(k) for k in fields})
    return buf.getvalue()


def figures(summary: list[dict], spec: CampaignSpec, folder: Path) -> list[Path]:
    """For a 1-key grid a line plot, for a 2-key grid a heat map per controller, of mean |e| and
    of the share within 5 cm. Other campaigns get no figure."""
    if spec.kind != "grid" or len(spec.keys) not in (1, 2):
        return []
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    quantities = (("mean_abs_m", "mean |e| (m)"), ("share_within_5cm", "share within 5 cm"))
    if len(spec.keys) == 1:
        key = spec.keys[0]
        xs = list(dict.fromkeys(p[key] for p in spec.points))
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
        for ax, (q, label) in zip(axes, quantities):
            for c in spec.controllers:
                ys = [next(s[q] for s in summary if s["controller"] == c and s[key] == x) for x in xs]
                ax.plot(_numeric(xs), ys, "o-", label=c)
            ax.set(xlabel=key, ylabel=label)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        path = folder / "campaign.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return [path]
    kx, ky = spec.keys
    xs = list(dict.fromkeys(p[kx] for p in spec.points))
    ys = list(dict.fromkeys(p[ky] for p in spec.points))
    for q, label in quantities:
        fig, axes = plt.subplots(1, len(spec.controllers), figsize=(4.8 * len(spec.controllers), 4),
                                 constrained_layout=True, squeeze=False)
        grids = {}
        for c in spec.controllers:
            grid = grids[c] = np.full((len(ys), len(xs)), np.nan)
            for s in summary:
                if s["controller"] == c:
                    grid[ys.index(s[ky]), xs.index(s[kx])] = s[q]
        finite = [g[np.isfinite(g)] for g in grids.values()]
        vals = np.concatenate(finite) if finite else np.array([])
        vmin, vmax = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 1.0)
        for ax, c in zip(axes[0], spec.controllers):   # one colour scale for all controllers
            grid = grids[c]
            im = ax.imshow(grid, origin="lower", aspect="auto", vmin=vmin, vmax=vmax,
                           cmap="viridis_r" if q == "mean_abs_m" else "viridis")
            for (iy, ix), v in np.ndenumerate(grid):
                ax.text(ix, iy, "n/a" if not np.isfinite(v) else (f"{v:.3f}" if q == "mean_abs_m" else f"{v:.0%}"),
                        ha="center", va="center", fontsize=7, color="k",
                        bbox=dict(boxstyle="round,pad=0.15", fc="w", ec="none", alpha=0.7))
            ax.set_xticks(range(len(xs)), [f"{x:g}" if isinstance(x, (int, float)) else str(x) for x in xs])
            ax.set_yticks(range(len(ys)), [f"{y:g}" if isinstance(y, (int, float)) else str(y) for y in ys])
            ax.set(xlabel=kx, ylabel=ky, title=f"{c}: {label}")
            fig.colorbar(im, ax=ax, shrink=0.8)
        path = folder / f"{q}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths


def _numeric(xs):
    return xs if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs) else [str(x) for x in xs]


# --- running ---------------------------------------------------------------------------------------
@dataclass
class CampaignResult:
    folder: Path
    spec: CampaignSpec
    rows: list
    summary: list
    complete: bool
    figures: list = field(default_factory=list)


def campaign_series(spec: CampaignSpec) -> list[runner.Series]:
    return [runner.Series(point=i, controller=c, preset=dict(runner.PRESETS[c]), seed=point_seed(spec.seed, i),
                          n_throws=spec.throws_per_point, values=dict(values), record=spec.traces)
            for i, values in enumerate(spec.points) for c in spec.controllers]


def write_reports(folder: Path, rows, spec: CampaignSpec, point_scenario=None) -> tuple[list, list, list]:
    """results.parquet, summary.csv, the maps (figures/) and, last, report.html (cosim.report) from
    the rows written so far. point_scenario(i): the scenario of point i (the geometry of the flight
    paths drawn from the traces)."""
    from cosim.results import write_parquet
    order = {c: i for i, c in enumerate(spec.controllers)}
    rows = sorted(rows, key=lambda r: (r["point"], order.get(r["controller"], 99), r["throw"]))
    if rows:
        write_parquet(rows, folder / "results.parquet")
    summ = summarise(rows, spec)
    write_text(folder / "summary.csv", summary_csv(summ, spec))
    figs = figures(summ, spec, folder / "figures")
    from cosim.report import campaign_report
    campaign_report(folder, rows, spec, figs, point_scenario or _point_scenarios(folder, spec))
    return rows, summ, figs


def _point_scenarios(folder: Path, spec: CampaignSpec):
    """point -> its scenario, from the folder's campaign.toml (loaded when first asked, kept)."""
    cache = {}

    def of(i: int):
        if i not in cache:
            from cosim.scenario import load_scenario
            data = tomllib.loads((Path(folder) / "campaign.toml").read_text())
            data.pop("campaign", None)
            base = load_scenario(overrides=data)
            cache[i] = load_scenario(overrides=point_tables(base.tables(), spec.points[i]))
        return cache[i]
    return of


def run(spec: CampaignSpec, base, per_point: list, fmu_path: Path, out: Path, *, workers: int | None = None,
        scheduler: str | None = None, resume: bool = False, force: bool = False,
        progress: bool = True) -> CampaignResult:
    import os
    out = Path(out)
    workers = workers or os.cpu_count() or 1
    series = campaign_series(spec)
    folder = RunFolder(out, resume=resume, force=force, outputs=OUTPUTS, settings_name="campaign.toml")

    def keep_trace(s, res):
        from cosim.master import ThrowResult
        columns, units, data = res.trace
        path = out / "traces" / f"p{s.point:05d}_{s.controller}_{res.row['throw'] + 1:04d}.csv"
        path.parent.mkdir(exist_ok=True)
        ThrowResult(columns, units, data, math.nan, math.nan, math.nan).write_csv(path)

    scenarios = {}

    def point_scenario(i):
        from cosim.scenario import load_scenario
        if i not in scenarios:
            scenarios[i] = load_scenario(overrides=per_point[i])
        return scenarios[i]

    _, (rows, summ, figs) = runner.run_to_folder(
        folder, campaign_toml(spec, base), series, lambda point: per_point[point], fmu_path,
        report=lambda rows: write_reports(out, rows, spec, point_scenario), what="campaign", workers=workers,
        scheduler=scheduler, t_max=base.experiment.t_max, on_result=keep_trace if spec.traces else None,
        progress=progress, on_error="record")
    return CampaignResult(out, spec, rows, summ, True, figs)
