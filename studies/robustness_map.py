#!/usr/bin/env python3
"""The robustness map: the controllers on plants they were not tuned on (docs/design.md section 7).

A grid over the belt stiffness, the object mass (the controller's model keeps assuming the 10 g of
[scenario]), the nominal model's scale on the true rigid parameters, the PD gains (x1 and x2) and
two marks. Each (gains, mark) pair is one campaign of the campaign runner (cosim.campaign: one
point = `throws` throws per controller with estimates carried, paired disturbances), so the map runs
on a process pool or a Dask cluster like any campaign. Writes to --out:

- `campaigns/<gains>_<mark>/`: each campaign's own folder (results.parquet, summary.csv, ...);
- `robustness.csv`: one row per point and controller (mean |e|, mean, std, refused, hits,
  largest number of saturated samples in a throw);
- `robustness.md`: the points as a table, proposed beside nominal (and the paper's law), and the
  worst points;
- `robustness.png`: heat maps of the proposed mean |e| over belt x mass, one panel per
  (gains, mark, scale); a point is framed when it misses 0.05 m or the nominal compensator by more
  than 1 cm.

    python studies/robustness_map.py                   # the full grid (180 points x 3 controllers x 10 throws)
    python studies/robustness_map.py --quick           # 16 points, a first look
    python studies/robustness_map.py --belt-known      # the belt observer given each plant's belt
    python studies/robustness_map.py --belt-calibrated # ... given the belt cosim calibrate-belt finds
    python studies/robustness_map.py --controller adapt_nu=4   # an FMU parameter at every point

Without --belt-known or --belt-calibrated the controllers run the FMU's defaults at every belt:
the proposed controller identifies the belt in each throw (belt_identify = 1, the FMU's default,
docs/design.md section 6.6; the presets nominal and paper set 0); `--controller belt_identify=0`
keeps the observer at its default 400 N m/rad (the FMU's defaults before the identification was
on by default). With --belt-known each (gains, mark) pair is one
campaign per belt, with [controller] belt_stiffness = that belt and belt_identify = 0.
With --belt-calibrated each point is a campaign of its own, belt_stiffness the value
cosim.calibrate.calibrate_belt finds on that robot (its belt, its object, the controller's
nominal model at that scale; two throws of the nominal compensator at the paper's gains and mark,
before the map runs; belt_identify = 0): what a user who calibrates the robot with its payload
gets.

The extended map (--extended) is a second, separate list of points: robots whose facts the
controller is not told, at the FMU's defaults (nothing in [controller]; belt_identify = 1, landing
feedback on, the FMU's release_latency its default 2 ms), on the paper scenario otherwise (belt
400 N m/rad, 10 g, PD x1, the paper's mark). Four axes, each point a `Robot`:

- solenoid latency the controller is not told: [disturbance] latency_mean_s (2, 5, 8 ms; its
  0.5 ms jitter stays);
- sensing quality: [disturbance] encoder_counts_per_rev and encoder_noise_rad (ENCODERS: 2^17
  counts + 10 urad, the paper robot; 2^14, 2^12 counts; 2^17 counts + 0.5 mrad of noise);
- the nominal model wrong in shape rather than scale: [nominal_model] one factor per rigid
  parameter (SHAPES: link 1 heavy and link 2 light, the reverse, the coupling and friction
  wrong; "x0.8" is the paper scenario's uniform model);
- air drag on the object's flight: [plant] air_drag (the plant's quadratic drag, Cd 0.47, 30 mm).

EXTENDED holds the points: the paper robot, each axis varied alone, and five combinations. Each
point is one campaign (out/campaigns_extended/<name>.toml and folder) whose one-point
[campaign.grid] has exactly the point's axis settings as keys, so results.parquet and
summary.csv carry them; `throws` carried throws per controller (nominal, the paper's law,
proposed). Writes robustness_extended.csv (one row per point and controller, with the mean |e|
over the second half of the throws), robustness_extended.md (the table, the worst points, the
goal per point as in the map) and robustness_extended.png (bars per point, log scale).

    python studies/robustness_map.py --extended --workers 2            # the 15 points
    python studies/robustness_map.py --extended --points base,lat8     # some of them
    python studies/robustness_map.py --extended --replot               # the table and figure again
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

TARGET_M = 0.05          # proposed mean |e| at every point
MARGIN_M = 0.01          # never worse than the nominal compensator by more than this
# the second mark and the release point `cosim plan --x-e -2.5 --y-e 0.3` chooses for it
MARKS = {"paper": {"mark": (-2.0, 0.5), "release": (0.265, 0.54)},
         "far": {"mark": (-2.5, 0.3), "release": (0.2395, 0.5381)}}
PAPER_KD = (2.0, 1.0)


@dataclass(frozen=True)
class Grid:
    """The values of each axis; every combination is a point."""
    belts_Nm_per_rad: tuple = (80.0, 200.0, 400.0, 1000.0, 2500.0)
    object_masses_kg: tuple = (0.01, 0.04, 0.1)
    model_scales: tuple = (0.5, 0.75, 1.0)
    gain_factors: tuple = (1.0, 2.0)
    marks: tuple = ("paper", "far")
    throws: int = 10
    seed: int = 1
    controllers: tuple = ("nominal", "paper", "proposed")

    def __post_init__(self):
        for name in ("belts_Nm_per_rad", "object_masses_kg", "model_scales", "gain_factors"):
            values = getattr(self, name)
            if not values or any(not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0) for v in values):
                raise ValueError(f"Grid.{name} = {values!r}: a non-empty tuple of positive numbers")
        unknown = [m for m in self.marks if m not in MARKS]
        if unknown or not self.marks:
            raise ValueError(f"Grid.marks = {self.marks!r}: a non-empty tuple of {', '.join(MARKS)}")
        if not (isinstance(self.throws, int) and 1 <= self.throws <= 1000):
            raise ValueError(f"Grid.throws = {self.throws!r}: an integer in [1, 1000]")

    @property
    def n_points(self) -> int:
        return (len(self.belts_Nm_per_rad) * len(self.object_masses_kg) * len(self.model_scales)
                * len(self.gain_factors) * len(self.marks))


QUICK = Grid(belts_Nm_per_rad=(200.0, 1000.0), object_masses_kg=(0.01, 0.1), model_scales=(0.5, 1.0),
             marks=("paper",))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v)


def parse_setting(text: str) -> tuple[str, object]:
    """NAME=VALUE of --controller: VALUE as a TOML boolean, an integer or a float."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"--controller {text!r}: expected NAME=VALUE, e.g. adapt_nu=4")
    value = value.strip()
    if value in ("true", "false"):
        return name.strip(), value == "true"
    try:
        return name.strip(), int(value)
    except ValueError:
        pass
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--controller {text!r}: VALUE must be true, false or a number") from None


def _toml_list(values) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def campaign_toml(grid: Grid, gain: float, mark: str, controller: dict | None = None,
                  belt: float | None = None, belt_model: float | None = None) -> str:
    """One campaign file: the paper scenario with this gain factor and mark, the 3-key grid;
    `controller` adds FMU parameters (by name) for every point and controller. With `belt`, the
    campaign is that one belt, and the grid has the two other keys; the controller's belt
    observer is given `belt_model` (its belt_stiffness; default: the belt itself)."""
    (x_e, y_e), (x_r, y_r) = MARKS[mark]["mark"], MARKS[mark]["release"]
    settings = dict(controller or {})
    if belt is not None:       # the observer is given this belt: no identification in the throw
        settings["belt_stiffness"] = float(belt if belt_model is None else belt_model)
        settings.setdefault("belt_identify", 0)
    extra = [f"{k} = {_toml_value(v)}" for k, v in settings.items()]
    plant = [] if belt is None else ["[plant]", f"belt_stiffness_Nm_per_rad = {float(belt)!r}"]
    belts = [] if belt is not None else [
        f'"plant.belt_stiffness_Nm_per_rad" = {_toml_list(grid.belts_Nm_per_rad)}']
    return "\n".join([
        "# written by studies/robustness_map.py",
        "[scenario]", f"mark_x_m = {x_e!r}", f"mark_y_m = {y_e!r}",
        "[controller]", f"x_r = {x_r!r}", f"y_r = {y_r!r}",
        f"KD1 = {PAPER_KD[0] * gain!r}", f"KD2 = {PAPER_KD[1] * gain!r}", *extra, *plant,
        "[campaign]", "controllers = [" + ", ".join(f'"{c}"' for c in grid.controllers) + "]",
        f"throws_per_point = {grid.throws}", f"seed = {grid.seed}",
        "[campaign.grid]", *belts,
        f'"plant.object_mass_kg" = {_toml_list(grid.object_masses_kg)}',
        f'"nominal_model.scale" = {_toml_list(grid.model_scales)}',
    ]) + "\n"


@dataclass
class PointResult:
    belt: float
    mass: float
    scale: float
    gain: float
    mark: str
    by_controller: dict = field(default_factory=dict)   # controller -> summary dict


def run_map(grid: Grid, out: Path, *, workers: int | None = None, resume: bool = False,
            force: bool = False, progress: bool = True, controller: dict | None = None,
            belt_mode: str = "default", calibrations: dict | None = None) -> list[PointResult]:
    """Runs the campaigns of the map: one per (gains, mark) with belt_mode "default" (the
    observer's default belt model at every belt), one per (gains, mark, belt) with the
    controller's belt_stiffness set to the plant's belt ("known"), or one per point with it set to
    `calibrations[(belt, mass, scale)]` ("calibrated": see belt_calibrations)."""
    from cosim.api import run_campaign
    from cosim.store import read_parquet
    if belt_mode not in BELT_MODES:
        raise ValueError(f"belt_mode = {belt_mode!r}; allowed: {', '.join(BELT_MODES)}")
    if belt_mode == "calibrated" and calibrations is None:
        calibrations = belt_calibrations(grid)
    points: dict = {}
    for gain in grid.gain_factors:
        for mark in grid.marks:
            for belt, robot in _campaigns_of(grid, belt_mode):
                name = f"kd{gain:g}_{mark}" + ("" if belt is None else f"_belt{belt:g}")
                sub_grid = grid
                model = None
                if robot is not None:
                    mass, scale = robot
                    name += f"_m{mass * 1000:g}g_x{scale:g}"
                    sub_grid = Grid(**{**grid.__dict__, "object_masses_kg": (mass,), "model_scales": (scale,)})
                    model = calibrations[(belt, mass, scale)]
                folder = out / "campaigns" / name
                folder.parent.mkdir(parents=True, exist_ok=True)
                toml = out / "campaigns" / f"{name}.toml"
                toml.write_text(campaign_toml(sub_grid, gain, mark, controller, belt, model))
                res = run_campaign(toml, out=folder, workers=workers, resume=resume, force=force,
                                   progress=progress)
                sat = {}
                for r in read_parquet(folder / "results.parquet"):
                    key = (r["point"], r["controller"])
                    sat[key] = max(sat.get(key, 0), int(r.get("saturated_samples") or 0))
                for s in res.summary:
                    b = s["plant.belt_stiffness_Nm_per_rad"] if belt is None else float(belt)
                    key = (b, s["plant.object_mass_kg"], s["nominal_model.scale"], gain, mark)
                    p = points.setdefault(key, PointResult(*key))
                    p.by_controller[s["controller"]] = dict(s, max_saturated=sat.get((s["point"], s["controller"]), 0))
    return list(points.values())


def _campaigns_of(grid: Grid, belt_mode: str):
    """(belt or None, (mass, scale) or None) per campaign of one (gains, mark) pair."""
    if belt_mode == "default":
        return [(None, None)]
    if belt_mode == "known":
        return [(belt, None) for belt in grid.belts_Nm_per_rad]
    return [(belt, (mass, scale)) for belt in grid.belts_Nm_per_rad for mass in grid.object_masses_kg
            for scale in grid.model_scales]


def verdict(p: PointResult) -> str:
    """'' when the proposed controller meets the target at this point, else why not."""
    pro, nom = p.by_controller.get("proposed"), p.by_controller.get("nominal")
    if pro is None:
        return "not run"
    why = []
    if pro["refused"]:
        why.append(f"{pro['refused']} refused")
    if pro["hits"] < pro["throws"]:
        why.append(f"{pro['throws'] - pro['hits']} missed the plane")
    m = pro["mean_abs_m"]
    if not (m <= TARGET_M):
        why.append(f"mean |e| {m:.3f} > {TARGET_M}")
    if nom is not None and not (m <= nom["mean_abs_m"] + MARGIN_M):
        why.append(f"{m - nom['mean_abs_m']:+.3f} vs nominal")
    return "; ".join(why)


FIELDS = ("belt_Nm_per_rad", "object_mass_kg", "model_scale", "gain_factor", "mark", "controller", "throws",
          "hits", "refused", "mean_abs_m", "mean_m", "std_m", "share_within_5cm", "max_saturated")


def write_csv(points: list[PointResult], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for p in points:
            for c, s in p.by_controller.items():
                w.writerow({"belt_Nm_per_rad": p.belt, "object_mass_kg": p.mass, "model_scale": p.scale,
                            "gain_factor": p.gain, "mark": p.mark, "controller": c,
                            **{k: s.get(k) for k in FIELDS[6:]}})


def _m(s, key="mean_abs_m") -> str:
    return "-" if s is None or not math.isfinite(s.get(key, math.nan)) else f"{s[key]:.3f}"


BELT_MODES = ("default", "known", "calibrated")


def belt_calibrations(grid: Grid) -> dict:
    """(belt, object mass, model scale) -> the stiffness cosim.calibrate.calibrate_belt finds on
    that robot: its belt and object, the controller's nominal model at that scale (the model the
    user has), two throws of the nominal compensator with the paper's gains at the paper's mark.
    The calibration a user runs once on the robot with the payload, before the throws; every
    (gains, mark) point of that robot then uses it."""
    from cosim.calibrate import calibrate_belt
    return {(belt, mass, scale): calibrate_belt({"plant": {"belt_stiffness_Nm_per_rad": float(belt),
                                                           "object_mass_kg": float(mass)},
                                                 "nominal_model": {"scale": float(scale)}}).stiffness
            for belt in grid.belts_Nm_per_rad for mass in grid.object_masses_kg for scale in grid.model_scales}


def belt_note(belt_mode: str, calibrations: dict | None = None) -> str:
    if belt_mode == "known":
        return "the belt observer given the plant's belt (belt_stiffness)"
    if belt_mode == "calibrated":
        per_belt: dict = {}
        for (b, _, _), k in (calibrations or {}).items():
            per_belt.setdefault(b, []).append(k)
        vals = ", ".join(f"{b:g} -> {min(ks):.0f}-{max(ks):.0f}" for b, ks in sorted(per_belt.items()))
        return ("the belt observer given the belt stiffness calibrated on each robot (its object and "
                f"nominal model; cosim calibrate-belt; plant belt -> belt_stiffness, N m/rad: {vals})")
    return ("the belt not given to the controller (belt_stiffness and belt_identify as the run's "
            "settings say: by default the proposed controller identifies it in the throw, belt_identify = 1; "
            "belt_identify = 0 keeps the observer at 400 N m/rad)")


def markdown(points: list[PointResult], grid: Grid, belt_mode: str = "default",
             calibrations: dict | None = None) -> str:
    fails = [p for p in points if verdict(p)]
    pro = [p for p in points if "proposed" in p.by_controller]
    worst = max(pro, key=lambda p: p.by_controller["proposed"]["mean_abs_m"], default=None)
    worst_rel = max(pro, key=lambda p: p.by_controller["proposed"]["mean_abs_m"]
                    - p.by_controller.get("nominal", {"mean_abs_m": math.inf})["mean_abs_m"], default=None)
    lines = [f"# Robustness map: mean |e| over {grid.throws} throws per point (m)", "",
             f"The FMU's defaults, {belt_note(belt_mode, calibrations)}.", "",
             f"{len(points)} points; the proposed controller misses the target (mean |e| <= {TARGET_M} m "
             f"and at most {MARGIN_M} m worse than the nominal compensator) at {len(fails)}.", ""]
    for title, p in (("worst proposed mean |e|", worst), ("worst against the nominal compensator", worst_rel)):
        if p is not None:
            lines.append(f"- {title}: belt {p.belt:g} N m/rad, object {p.mass * 1000:g} g, model x{p.scale:g}, "
                         f"PD x{p.gain:g}, mark {p.mark}: proposed {_m(p.by_controller['proposed'])}, "
                         f"nominal {_m(p.by_controller.get('nominal'))}, paper's law {_m(p.by_controller.get('paper'))}")
    lines += ["", "| belt (N m/rad) | object (g) | model scale | PD | mark | nominal | paper's law | proposed "
              "| proposed refused | proposed max sat. | verdict |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in sorted(points, key=lambda p: (p.mark, p.gain, p.scale, p.belt, p.mass)):
        s = p.by_controller.get("proposed", {})
        lines.append(f"| {p.belt:g} | {p.mass * 1000:g} | {p.scale:g} | x{p.gain:g} | {p.mark} | "
                     f"{_m(p.by_controller.get('nominal'))} | {_m(p.by_controller.get('paper'))} | {_m(s or None)} | "
                     f"{s.get('refused', '-')} | {s.get('max_saturated', '-')} | {verdict(p) or 'ok'} |")
    return "\n".join(lines) + "\n"


def heat_map(points: list[PointResult], grid: Grid, path: Path, belt_mode: str = "default",
             calibrations: dict | None = None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    rows = [(g, m) for g in grid.gain_factors for m in grid.marks]
    ncol = len(grid.model_scales)
    fig, axes = plt.subplots(len(rows), ncol, figsize=(3.4 * ncol, 2.8 * len(rows)), squeeze=False,
                             constrained_layout=True)
    by = {(p.belt, p.mass, p.scale, p.gain, p.mark): p for p in points}
    belts, masses = list(grid.belts_Nm_per_rad), list(grid.object_masses_kg)
    image = None
    for r, (gain, mark) in enumerate(rows):
        for c, scale in enumerate(grid.model_scales):
            ax = axes[r][c]
            z = np.full((len(belts), len(masses)), np.nan)
            for i, b in enumerate(belts):
                for j, m in enumerate(masses):
                    p = by.get((b, m, scale, gain, mark))
                    if p is None or "proposed" not in p.by_controller:
                        continue
                    z[i, j] = p.by_controller["proposed"]["mean_abs_m"]
                    ax.text(j, i, "-" if not np.isfinite(z[i, j]) else f"{z[i, j] * 100:.1f}", ha="center",
                            va="center", fontsize=7)
                    if verdict(p):
                        ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="red", lw=1.5))
            image = ax.imshow(z, origin="lower", cmap="viridis", vmin=0.0, vmax=0.1, aspect="auto")
            ax.set_xticks(range(len(masses)), [f"{m * 1000:g}" for m in masses], fontsize=7)
            ax.set_yticks(range(len(belts)), [f"{b:g}" for b in belts], fontsize=7)
            ax.set_title(f"PD x{gain:g}, mark {mark}, model x{scale:g}", fontsize=8)
            if c == 0:
                ax.set_ylabel("belt (N m/rad)", fontsize=7)
            if r == len(rows) - 1:
                ax.set_xlabel("object (g)", fontsize=7)
    fig.colorbar(image, ax=axes, shrink=0.6, label="proposed mean |e| (m); numbers in cm")
    import textwrap
    title = (f"Proposed controller, mean |e| over {grid.throws} throws (red frame: > {TARGET_M} m "
             f"or > nominal + {MARGIN_M} m); {belt_note(belt_mode, calibrations)}")
    fig.suptitle("\n".join(textwrap.wrap(title, 30 * ncol + 20)), fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_calibrations(calibrations: dict, path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["belt_Nm_per_rad", "object_mass_kg", "model_scale", "belt_stiffness_calibrated"])
        for (belt, mass, scale), k in sorted(calibrations.items()):
            w.writerow([belt, mass, scale, repr(float(k))])


_FLOATS = ("mean_abs_m", "mean_m", "std_m", "share_within_5cm")   # the summary's float columns


def _summary(row: dict, fields: tuple, floats: tuple = _FLOATS) -> dict:
    """A controller's summary from a CSV row: the given columns, floats or ints."""
    return {k: (float(v) if k in floats else int(v)) for k, v in row.items() if k in fields}


def read_results(out: Path) -> tuple[list[PointResult], dict | None]:
    """The points of robustness.csv in `out` (and calibrations.csv when there is one): what
    --replot draws again without running a throw."""
    path = out / "robustness.csv"
    if not path.is_file():
        raise FileNotFoundError(f"--replot: no {path} (run the map into --out first)")
    points: dict = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            key = (float(r["belt_Nm_per_rad"]), float(r["object_mass_kg"]), float(r["model_scale"]),
                   float(r["gain_factor"]), r["mark"])
            s = _summary(r, FIELDS[6:])
            points.setdefault(key, PointResult(*key)).by_controller[r["controller"]] = s
    calibrations = None
    cal = out / "calibrations.csv"
    if cal.is_file():
        with open(cal, newline="") as f:
            calibrations = {(float(r["belt_Nm_per_rad"]), float(r["object_mass_kg"]), float(r["model_scale"])):
                            float(r["belt_stiffness_calibrated"]) for r in csv.DictReader(f)}
    return list(points.values()), calibrations


def grid_of(points: list[PointResult], throws: int) -> Grid:
    def axis(name):
        return tuple(sorted({getattr(p, name) for p in points}))
    return Grid(belts_Nm_per_rad=axis("belt"), object_masses_kg=axis("mass"), model_scales=axis("scale"),
                gain_factors=axis("gain"), marks=tuple(m for m in MARKS if m in {p.mark for p in points}),
                throws=throws)



# --- the extended map (--extended) -------------------------------------------------------------
# Robots whose facts the controller is not told, at the FMU's defaults (belt_identify = 1 and the
# landing feedback on; the FMU's release_latency stays at its default 2 ms): the paper robot with
# one fact changed at a time, and a few combinations. Belt 400 N m/rad, the 10 g object, PD x1 and
# the paper's mark throughout (the grid above covers those).

FMU_RELEASE_LATENCY_S = 0.002     # the FMU's release_latency default: what the controller assumes
LATENCY_RANGE_S = (0.0, 0.1)      # plant.Disturbance latency_mean_s's allowed range
# sensing quality: [disturbance] encoder_counts_per_rev, encoder_noise_rad
ENCODERS = {"2^17+10urad": (2 ** 17, 1.0e-5),     # the paper robot (plant.Disturbance's defaults)
            "2^14+10urad": (2 ** 14, 1.0e-5),
            "2^12+10urad": (2 ** 12, 1.0e-5),
            "2^17+0.5mrad": (2 ** 17, 5.0e-4)}
# the nominal model (and the adaptive controllers' initial estimates) as factors on the true rigid
# parameters: "x0.8" is the paper scenario's (every parameter 20 % light, wrong in scale only);
# the others are wrong in shape, some parameters light, some heavy
SHAPES = {"x0.8": {"scale": 0.8},
          "L1heavy_L2light": {"M11": 1.3, "M12": 1.0, "M22": 0.7, "Mg1": 1.2, "Mg2": 0.8,
                              "D1": 1.0, "D2": 0.6, "F1": 1.2, "F2": 0.6},
          "L1light_L2heavy": {"M11": 0.7, "M12": 1.2, "M22": 1.3, "Mg1": 0.7, "Mg2": 1.3,
                              "D1": 0.6, "D2": 1.2, "F1": 0.6, "F2": 1.3},
          "coupling_friction": {"M11": 1.0, "M12": 0.5, "M22": 1.0, "Mg1": 1.1, "Mg2": 0.9,
                                "D1": 1.6, "D2": 1.6, "F1": 0.5, "F2": 0.5}}


@dataclass(frozen=True)
class Robot:
    """One point of the extended map: the plant's solenoid latency (mean; its 0.5 ms jitter
    stays), the encoders, the nominal model's shape and the object's air drag."""
    name: str
    latency_s: float = FMU_RELEASE_LATENCY_S
    encoder: str = "2^17+10urad"
    shape: str = "x0.8"
    air_drag: bool = False

    def __post_init__(self):
        lo, hi = LATENCY_RANGE_S
        if isinstance(self.latency_s, bool) or not isinstance(self.latency_s, (int, float)) \
                or not lo <= self.latency_s <= hi:
            raise ValueError(f"Robot {self.name!r}: latency_s = {self.latency_s!r}; allowed: [{lo}, {hi}] s")
        if self.encoder not in ENCODERS:
            raise ValueError(f"Robot {self.name!r}: encoder = {self.encoder!r}; allowed: {', '.join(ENCODERS)}")
        if self.shape not in SHAPES:
            raise ValueError(f"Robot {self.name!r}: shape = {self.shape!r}; allowed: {', '.join(SHAPES)}")
        if not isinstance(self.air_drag, bool):
            raise ValueError(f"Robot {self.name!r}: air_drag = {self.air_drag!r}; allowed: true, false")

    def settings(self) -> dict:
        """The dotted scenario keys this robot sets: exactly the four axes, nothing else."""
        counts, noise = ENCODERS[self.encoder]
        return {"disturbance.latency_mean_s": float(self.latency_s),
                "disturbance.encoder_counts_per_rev": int(counts),
                "disturbance.encoder_noise_rad": float(noise),
                **{f"nominal_model.{k}": float(v) for k, v in SHAPES[self.shape].items()},
                "plant.air_drag": self.air_drag}

    def describe(self) -> str:
        return (f"latency {self.latency_s * 1000:g} ms (FMU told {FMU_RELEASE_LATENCY_S * 1000:g} ms), "
                f"encoders {self.encoder}, model {self.shape}, air drag {'on' if self.air_drag else 'off'}")


EXTENDED = (
    Robot("base"),
    Robot("lat5", latency_s=0.005), Robot("lat8", latency_s=0.008),
    Robot("enc14", encoder="2^14+10urad"), Robot("enc12", encoder="2^12+10urad"),
    Robot("noise500u", encoder="2^17+0.5mrad"),
    Robot("shapeA", shape="L1heavy_L2light"), Robot("shapeB", shape="L1light_L2heavy"),
    Robot("shapeC", shape="coupling_friction"),
    Robot("drag", air_drag=True),
    Robot("lat5_drag_A", latency_s=0.005, shape="L1heavy_L2light", air_drag=True),
    Robot("lat8_drag_B", latency_s=0.008, shape="L1light_L2heavy", air_drag=True),
    Robot("lat5_enc14_C_drag", latency_s=0.005, encoder="2^14+10urad", shape="coupling_friction",
          air_drag=True),
    Robot("lat8_enc14_A_drag", latency_s=0.008, encoder="2^14+10urad", shape="L1heavy_L2light",
          air_drag=True),
    Robot("lat8_enc12_A_drag", latency_s=0.008, encoder="2^12+10urad", shape="L1heavy_L2light",
          air_drag=True),
)
EXTENDED_BY_NAME = {r.name: r for r in EXTENDED}


def parse_points(text: str) -> tuple:
    """--points NAME,NAME,...: a subset of the extended map's robots."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in EXTENDED_BY_NAME]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"--points {text!r}: unknown point {', '.join(map(repr, unknown)) or '(none given)'}; "
            f"allowed: a comma-separated list of {', '.join(EXTENDED_BY_NAME)}")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"--points {text!r}: a point is named twice")
    return tuple(EXTENDED_BY_NAME[n] for n in names)


def extended_toml(robot: Robot, throws: int = 10, seed: int = 1,
                  controllers: tuple = ("nominal", "paper", "proposed"), controller: dict | None = None) -> str:
    """One robot's campaign file: the paper scenario (nothing in [controller]: the FMU's defaults,
    told nothing of the robot) and a one-point grid whose keys are the robot's axis settings, so
    that results.parquet and summary.csv carry them as columns. `controller` adds FMU parameters
    (--controller)."""
    if not (isinstance(throws, int) and not isinstance(throws, bool) and 1 <= throws <= 1000):
        raise ValueError(f"throws = {throws!r}: an integer in [1, 1000]")
    extra = [f"{k} = {_toml_value(v)}" for k, v in (controller or {}).items()]
    return "\n".join([
        f"# written by studies/robustness_map.py --extended: robot {robot.name} ({robot.describe()})",
        *(["[controller]", *extra] if extra else []),
        "[campaign]", "controllers = [" + ", ".join(f'"{c}"' for c in controllers) + "]",
        f"throws_per_point = {throws}", f"seed = {seed}",
        "[campaign.grid]",
        *(f'"{k}" = [{_toml_value(v)}]' for k, v in robot.settings().items()),
    ]) + "\n"


@dataclass
class RobotResult:
    robot: Robot
    by_controller: dict = field(default_factory=dict)   # controller -> summary dict
    seed: int = 1                                        # the campaign's seed


def run_extended(robots: tuple, out: Path, *, throws: int = 10, seed: int = 1,
                 controllers: tuple = ("nominal", "paper", "proposed"), workers: int | None = None,
                 resume: bool = False, force: bool = False, progress: bool = True,
                 controller: dict | None = None) -> list[RobotResult]:
    """One campaign per robot into out/campaigns_extended/<name>/; per controller its summary and
    the mean |e| over the second half of the throws (mean_abs_late_m) and the most saturated
    samples in a throw."""
    from cosim.api import run_campaign
    from cosim.store import read_parquet
    results = []
    for robot in robots:
        folder = out / "campaigns_extended" / robot.name
        folder.parent.mkdir(parents=True, exist_ok=True)
        toml = out / "campaigns_extended" / f"{robot.name}.toml"
        toml.write_text(extended_toml(robot, throws, seed, controllers, controller))
        res = run_campaign(toml, out=folder, workers=workers, resume=resume, force=force, progress=progress)
        rows = read_parquet(folder / "results.parquet")
        r = RobotResult(robot, seed=seed)
        for s in res.summary:
            c = s["controller"]
            mine = [x for x in rows if x["controller"] == c]
            late = [abs(x["target_error_m"]) for x in mine
                    if x["throw"] >= throws // 2 and x["target_error_m"] is not None
                    and math.isfinite(x["target_error_m"])]
            r.by_controller[c] = dict(s, max_saturated=max((int(x.get("saturated_samples") or 0) for x in mine),
                                                           default=0),
                                      mean_abs_late_m=(sum(late) / len(late)) if late else math.nan)
        results.append(r)
    return results


EXT_FIELDS = ("robot", "seed", "latency_s", "encoder", "encoder_counts_per_rev", "encoder_noise_rad", "nominal_shape",
              "air_drag", "controller", "throws", "hits", "refused", "mean_abs_m", "mean_abs_late_m", "mean_m",
              "std_m", "share_within_5cm", "max_saturated")
_EXT_FLOATS = _FLOATS + ("mean_abs_late_m",)


def write_extended_csv(results: list[RobotResult], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=EXT_FIELDS)
        w.writeheader()
        for r in results:
            counts, noise = ENCODERS[r.robot.encoder]
            for c, s in r.by_controller.items():
                w.writerow({"robot": r.robot.name, "seed": r.seed, "latency_s": r.robot.latency_s, "encoder": r.robot.encoder,
                            "encoder_counts_per_rev": counts, "encoder_noise_rad": noise,
                            "nominal_shape": r.robot.shape, "air_drag": r.robot.air_drag, "controller": c,
                            **{k: s.get(k) for k in EXT_FIELDS[9:]}})


def read_extended(out: Path) -> list[RobotResult]:
    path = out / "robustness_extended.csv"
    if not path.is_file():
        raise FileNotFoundError(f"--replot --extended: no {path} (run the extended map into --out first)")
    results: dict = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            robot = Robot(row["robot"], float(row["latency_s"]), row["encoder"], row["nominal_shape"],
                          row["air_drag"] == "True")
            s = _summary(row, EXT_FIELDS[9:], _EXT_FLOATS)
            results.setdefault(robot.name, RobotResult(robot, seed=int(row["seed"]))).by_controller[row["controller"]] = s
    return list(results.values())


def _shape_text(shape: str) -> str:
    f = SHAPES[shape]
    return f"all x{f['scale']:g}" if "scale" in f else " ".join(f"{k} x{v:g}" for k, v in f.items())


def extended_markdown(results: list[RobotResult], throws: int) -> str:
    fails = [r for r in results if verdict(r)]
    pro = [r for r in results if "proposed" in r.by_controller]
    worst = max(pro, key=lambda r: r.by_controller["proposed"]["mean_abs_m"], default=None)
    worst_rel = max(pro, key=lambda r: r.by_controller["proposed"]["mean_abs_m"]
                    - r.by_controller.get("nominal", {"mean_abs_m": math.inf})["mean_abs_m"], default=None)
    seeds = ", ".join(str(x) for x in sorted({r.seed for r in results}))
    lines = [f"# Extended robustness map: mean |e| over {throws} carried throws per point (m), seed {seeds}", "",
             "The FMU's defaults (belt_identify = 1, landing feedback on, release_latency "
             f"{FMU_RELEASE_LATENCY_S * 1000:g} ms), told nothing of the robot: belt 400 N m/rad, 10 g object, "
             "PD x1, the paper's mark.", "",
             f"{len(results)} points; the proposed controller misses the goal (no refused throw, every throw a "
             f"hit, mean |e| <= {TARGET_M} m, at most {MARGIN_M} m worse than the nominal compensator) at "
             f"{len(fails)}" + (": " + ", ".join(r.robot.name for r in fails) if fails else "") + ".", ""]
    for title, r in (("worst proposed mean |e|", worst), ("worst against the nominal compensator", worst_rel)):
        if r is not None:
            lines.append(f"- {title}: {r.robot.name} ({r.robot.describe()}): proposed "
                         f"{_m(r.by_controller['proposed'])} (throws {throws // 2 + 1}-{throws}: "
                         f"{_m(r.by_controller['proposed'], 'mean_abs_late_m')}), nominal "
                         f"{_m(r.by_controller.get('nominal'))}, paper's law {_m(r.by_controller.get('paper'))}")
    lines += ["", "Nominal models: " + "; ".join(f"{k}: {_shape_text(k)}" for k in SHAPES) + ".", "",
              "| point | latency (ms) | encoders | nominal model | air drag | nominal | paper's law | proposed "
              f"| proposed, throws {throws // 2 + 1}-{throws} | proposed refused | proposed max sat. | verdict |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        s = r.by_controller.get("proposed", {})
        lines.append(f"| {r.robot.name} | {r.robot.latency_s * 1000:g} | {r.robot.encoder} | {r.robot.shape} | "
                     f"{'on' if r.robot.air_drag else 'off'} | {_m(r.by_controller.get('nominal'))} | "
                     f"{_m(r.by_controller.get('paper'))} | {_m(s or None)} | {_m(s or None, 'mean_abs_late_m')} | "
                     f"{s.get('refused', '-')} | {s.get('max_saturated', '-')} | {verdict(r) or 'ok'} |")
    return "\n".join(lines) + "\n"


def extended_figure(results: list[RobotResult], throws: int, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    names = [r.robot.name for r in results]
    y = np.arange(len(results))
    fig, ax = plt.subplots(figsize=(8.0, 0.42 * len(results) + 1.6), constrained_layout=True)
    for k, (c, colour) in enumerate((("nominal", "tab:gray"), ("paper", "tab:orange"), ("proposed", "tab:blue"))):
        v = [r.by_controller.get(c, {}).get("mean_abs_m", np.nan) for r in results]
        if np.all(np.isnan(v)):
            continue
        ax.barh(y + (k - 1) * 0.27, v, height=0.27, color=colour, label=c)
    ax.axvline(TARGET_M, color="red", lw=1, ls="--", label=f"goal {TARGET_M} m")
    ax.set_yticks(y, names, fontsize=8)
    for tick, r in zip(ax.get_yticklabels(), results):
        if verdict(r):
            tick.set_color("red")
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlabel(f"mean |e| over {throws} carried throws (m, log)")
    ax.set_title("Extended robustness map, the FMU's defaults told nothing (red name: the proposed "
                 "controller misses the goal)", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a 16-point grid instead of the full one")
    ap.add_argument("--out", help="output folder (default runs/robustness; with --extended runs/robustness_extended)")
    ap.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    ap.add_argument("--throws", type=int, help="throws per point and controller (default 10)")
    ap.add_argument("--seed", type=int, help="the campaigns' seed (default 1; every point draws its own from it)")
    ap.add_argument("--resume", action="store_true", help="complete interrupted campaigns")
    ap.add_argument("--force", action="store_true", help="overwrite earlier results in --out")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    ap.add_argument("--controller", type=parse_setting, action="append", default=[], metavar="NAME=VALUE",
                    help="an FMU parameter for every point and controller (repeatable), e.g. adapt_nu=4")
    belt = ap.add_mutually_exclusive_group()
    belt.add_argument("--belt-known", action="store_true",
                      help="the controller's belt observer is given the plant's belt (belt_stiffness) at every point")
    belt.add_argument("--belt-calibrated", action="store_true",
                      help="the observer is given the belt stiffness cosim calibrate-belt finds on each "
                           "robot (belt, object, nominal model)")
    ap.add_argument("--replot", action="store_true",
                    help="draw robustness.md and robustness.png again from --out's robustness.csv (no throws)")
    ap.add_argument("--extended", action="store_true",
                    help="the extended map instead: solenoid latency the FMU is not told, encoders, nominal "
                         "models wrong in shape, air drag (robustness_extended.md/.csv/.png; default --out "
                         "runs/robustness_extended)")
    ap.add_argument("--points", type=parse_points, metavar="NAME,...",
                    help="with --extended: only these points (" + ", ".join(EXTENDED_BY_NAME) + ")")
    args = ap.parse_args(argv)
    if args.points is not None and not args.extended:
        ap.error(f"--points {','.join(r.name for r in args.points)}: only with --extended")
    if args.throws is not None and not 1 <= args.throws <= 1000:
        ap.error(f"--throws {args.throws}: allowed: an integer in [1, 1000]")
    if args.seed is not None and not 0 <= args.seed <= 2 ** 63 - 1:
        ap.error(f"--seed {args.seed}: allowed: an integer in [0, 2**63 - 1]")
    if args.extended:
        for flag, given in (("--quick", args.quick), ("--belt-known", args.belt_known),
                            ("--belt-calibrated", args.belt_calibrated)):
            if given:
                ap.error(f"{flag} with --extended: the extended map runs the FMU's defaults on its own points; "
                         "allowed with it: --points, --throws, --seed, --controller, --workers, --out, --resume, --force, "
                         "--replot, --no-progress")
        return main_extended(args)
    belt_mode = "known" if args.belt_known else "calibrated" if args.belt_calibrated else "default"
    if args.replot:
        out = Path(args.out or "runs/robustness")
        points, calibrations = read_results(out)
        if belt_mode == "calibrated" and calibrations is None:
            raise SystemExit(f"--replot --belt-calibrated: no {out / 'calibrations.csv'}")
        throws = max(s["throws"] for p in points for s in p.by_controller.values())
        grid = grid_of(points, throws)
        (out / "robustness.md").write_text(markdown(points, grid, belt_mode, calibrations))
        heat_map(points, grid, out / "robustness.png", belt_mode, calibrations)
        print(f"{len(points)} points drawn again into {out}/robustness.md and robustness.png")
        return 0
    grid = QUICK if args.quick else Grid()
    if args.throws is not None:
        grid = Grid(**{**grid.__dict__, "throws": args.throws})
    if args.seed is not None:
        grid = Grid(**{**grid.__dict__, "seed": args.seed})
    out = Path(args.out or "runs/robustness")
    t0 = time.perf_counter()
    calibrations = belt_calibrations(grid) if belt_mode == "calibrated" else None
    if calibrations is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_calibrations(calibrations, out / "calibrations.csv")
    points = run_map(grid, out, workers=args.workers, resume=args.resume, force=args.force,
                     progress=not args.no_progress, controller=dict(args.controller),
                     belt_mode=belt_mode, calibrations=calibrations)
    write_csv(points, out / "robustness.csv")
    md = markdown(points, grid, belt_mode, calibrations)
    (out / "robustness.md").write_text(md)
    heat_map(points, grid, out / "robustness.png", belt_mode, calibrations)
    print("\n".join(md.splitlines()[:8]))
    print(f"{grid.n_points} points in {time.perf_counter() - t0:.0f} s; table and heat map in {out}/")
    return 0


def main_extended(args) -> int:
    out = Path(args.out or "runs/robustness_extended")
    if args.replot:
        results = read_extended(out)
        throws = max(s["throws"] for r in results for s in r.by_controller.values())
    else:
        throws = 10 if args.throws is None else args.throws
        t0 = time.perf_counter()
        results = run_extended(args.points or EXTENDED, out, throws=throws, workers=args.workers,
                               seed=1 if args.seed is None else args.seed,
                               resume=args.resume, force=args.force, progress=not args.no_progress,
                               controller=dict(args.controller))
        write_extended_csv(results, out / "robustness_extended.csv")
    md = extended_markdown(results, throws)
    (out / "robustness_extended.md").write_text(md)
    extended_figure(results, throws, out / "robustness_extended.png")
    print("\n".join(md.splitlines()[:9]))
    if not args.replot:
        print(f"{len(results)} points in {time.perf_counter() - t0:.0f} s; table and figure in {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
