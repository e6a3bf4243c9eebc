"""Find the robot's belt stiffness with the robot itself (docs/design.md section 6.3).

    from cosim.calibrate import calibrate_belt
    cal = calibrate_belt("my_robot.toml")          # or None: the paper robot
    print(cal.stiffness, cal.report())

The belt observer of the release prediction needs `belt_stiffness`; with a wrong one it predicts
the release instant off by the belt's twist. The observer's output `obs_innovation` says how well
its model explains the motor encoders, so the procedure is:

1. a few throws of the nominal compensator (mode 0, whose control does not use the observer), on
   the robot: here the scenario's plant with its seeded disturbance (throws 0, 1, ... of its
   experiment seed), recording the encoder readings of every sample;
2. the recorded readings replayed into the controller FMU once per candidate stiffness: in mode 0
   the torques, and so the readings, do not depend on `belt_stiffness`, so every candidate sees
   the same motion (as an offline fit of a logged throw would);
3. per candidate the rms of `obs_innovation` from sample SKIP to the release, pooled over the
   throws; on a geometric grid the softest local minimum within MIN_RATIO of the smallest local
   minimum, refined by golden-section search in log k between its neighbours;
4. the same scan with the observer's rigid model scaled: the nominal model (the phi*_0 the
   nominal compensator uses) times each of `model_scales`, given to the observer as its model
   (observer_model = 2 with phi*_nom = s phi*_0). The belt is the one of the scale whose minimum
   is smallest. Why: with a wrong rigid model the observer explains the encoders best with a wrong
   belt (the nominal model at half the truth on an 80 N m/rad belt gives 135-165 N m/rad), while
   the controller's estimates will learn the rigid model over the throws and then need the true
   belt. With the scale free the fit finds both (scale 2 there, and 84 N m/rad). The scale is
   reported, not written: it is the calibration's nuisance parameter, and the controller's model
   stays the user's. `model_scales = (1,)` is the scan with the nominal model as given.

Why the softest: the FMU samples at Ts, so a model whose belt mode aliases onto the true one
(f_model = 1/Ts - f_true) explains the encoders almost as well; the scan shows that second dip at
several times the true stiffness. For a belt whose mode is above half the sample rate (about
1,800 N m/rad with the paper robot's inertias) the true value and its alias cannot be told apart
and the softer of the two is returned. Everything is bounded: at most MAX_POINTS candidates,
MAX_THROWS throws, REFINE_ITERATIONS refinement steps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from cosim.controller_fmu import ControllerError, ControllerFMU, ESTIMATES, INPUTS
from cosim.files import atomic_write
from cosim import master
from cosim.fmus import controller_fmu
from cosim.controller_fmu import checked_scenario
from cosim.scenario import check_number
from cosim.tasks import make_plant

SKIP = 10                    # samples at the start left out (the observer's transient)
MIN_RATIO = 1.25             # a local minimum counts if within this factor of the smallest
MAX_POINTS, MAX_THROWS = 64, 20
REFINE_ITERATIONS = 16       # golden-section steps: the bracket shrinks by 0.618 each
DEFAULT_RANGE = (20.0, 5000.0)
MODEL_SCALES = (0.5, 0.71, 1.0, 1.41, 2.0)   # the observer's rigid model: the nominal one times these
MAX_SCALES = 16


@dataclass
class BeltCalibration:
    stiffness: float                          # N m/rad, the value to give `belt_stiffness`
    scan: list = field(default_factory=list)  # (candidate N m/rad, rms of obs_innovation), the grid
                                              # at the chosen model scale
    model_scale: float = 1.0                  # the observer's rigid model / the nominal one that fits best
    scale_scan: list = field(default_factory=list)  # (scale, its best grid candidate, its rms)
    rms: float = math.nan                     # the rms at the chosen stiffness
    throws: int = 0
    samples: int = 0                          # samples per candidate that entered the rms
    plant_belt: float | None = None           # the scenario plant's own value (a check, not used)

    def report(self) -> str:
        lines = [f"belt stiffness from {self.throws} nominal throws ({self.samples} samples per "
                 f"candidate): {self.stiffness:.1f} N m/rad"]
        if self.plant_belt is not None:
            lines[0] += f" (the scenario's plant: {self.plant_belt:g})"
        if len(self.scale_scan) > 1:
            lines.append(f"  the observer's rigid model fitted best at {self.model_scale:g} x the nominal "
                         "model (a nuisance of the fit, not written: the estimates learn it)")
            lines += [f"    x{s:<5g} best candidate {k:8.1f} N m/rad, rms {r:.5f}"
                      + ("  <- chosen" if s == self.model_scale else "")
                      for s, k, r in self.scale_scan]
        lines.append("  candidate N m/rad   rms obs_innovation")
        rows = sorted([*self.scan, (self.stiffness, self.rms)])
        for k, r in rows:
            mark = "  <- chosen (refined)" if k == self.stiffness else ""
            lines.append(f"  {k:17.1f}   {r:.5f}{mark}")
        return "\n".join(lines)


def calibrate_belt(config=None, *, throws: int = 2, points: int = 15,
                   stiffness_range: tuple = DEFAULT_RANGE, model_scales: tuple = MODEL_SCALES,
                   fmu: str | Path | None = None, fmi_version: int = 2) -> BeltCalibration:
    """The belt stiffness that best explains the encoders of `throws` nominal throws of the
    scenario's plant (module doc). config: a scenario (TOML path, tables dict, Scenario or None
    for the paper robot). ValueError naming the argument for settings out of range, and when the
    scan finds no minimum inside the range (the rms still falling at an end)."""
    lo_hi = tuple(stiffness_range) if isinstance(stiffness_range, (tuple, list)) else (stiffness_range,)
    errors = [e for e in (check_number("throws", throws, 1, MAX_THROWS, integer=True),
                          check_number("points", points, 5, MAX_POINTS, integer=True)) if e]
    if len(lo_hi) != 2:
        errors.append(f"stiffness_range = {stiffness_range!r} must be two numbers (low, high)")
    else:
        errors += [e for e in (check_number("stiffness_range low [N m/rad]", lo_hi[0], 1.0, 1e6),
                               check_number("stiffness_range high [N m/rad]", lo_hi[1], 1.0, 1e6)) if e]
        if not any(e.startswith("stiffness_range") for e in errors) and not lo_hi[1] >= 2.0 * lo_hi[0]:
            errors.append(f"stiffness_range = {tuple(lo_hi)!r}: high must be at least twice low")
    scales = tuple(model_scales) if isinstance(model_scales, (tuple, list)) else (model_scales,)
    if not 1 <= len(scales) <= MAX_SCALES:
        errors.append(f"model_scales = {model_scales!r}: 1 to {MAX_SCALES} numbers")
    else:
        errors += [e for e in (check_number("model_scales", v, 0.1, 10.0) for v in scales) if e]
    if errors:
        raise ValueError("calibrate_belt: " + "; ".join(errors))
    path = controller_fmu(fmi_version, fmu)
    scenario = checked_scenario(config, path)
    params = scenario.controller_parameters({"mode": 0, "belt_identify": 0})
    if int(params.get("link_state_source", 1)) == 0:
        params["link_state_source"] = 1          # the observer must run to report its innovations
    logs = []
    with ControllerFMU(path) as ctl:
        for i in range(throws):
            r = master.run_throw(ctl, make_plant(scenario, scenario.experiment.seed, i), params)
            rel = np.flatnonzero(r.column("release"))
            if rel.size == 0:
                raise RuntimeError(f"calibrate_belt: nominal throw {i} did not release; the scan needs "
                                   f"throws that reach the release")
            k_rel = int(rel[0])
            if k_rel <= SKIP + 5:
                raise RuntimeError(f"calibrate_belt: nominal throw {i} released at sample {k_rel}, too "
                                   f"early for a scan (needs more than {SKIP + 5})")
            inputs = np.column_stack([r.column(n) for n in INPUTS])[:k_rel + 1]
            logs.append((r.column("time")[:k_rel + 1], inputs, r.column("theta2")[:k_rel + 1]))
        phi0 = {n: float(params[f"{n}_0"]) for n in ESTIMATES}
        grid = np.geomspace(lo_hi[0], lo_hi[1], points)
        _check_range_ends(ctl, params, logs, grid, lo_hi)
        fits = []                                  # (rms, scale, index, values, rms function)
        scanned = {}                               # scale -> its grid values
        for scale in scales:
            at_scale = params if scale == 1.0 else {**params, "observer_model": 2,
                                                    **{f"{n}_nom": scale * v for n, v in phi0.items()}}
            rms = _cached_rms(ctl, at_scale, logs)
            values = scanned[scale] = [rms(float(k)) for k in grid]
            i = _softest_minimum(values)
            if i is not None:
                fits.append((values[i], scale, i, values, rms))
        if not fits:        # name the end of the nominal model's scan (or the first scale's)
            values = scanned.get(1.0, scanned[scales[0]])
            j = int(np.nanargmin(values)) if any(math.isfinite(v) for v in values) else 0
            end = "low" if j == 0 else "high"
            raise ValueError(f"calibrate_belt: the innovations are smallest at the {end} end of "
                             f"stiffness_range = ({lo_hi[0]:g}, {lo_hi[1]:g}) N m/rad "
                             f"({grid[j]:.4g}) at every model scale; widen the range")
        _, scale, i, values, rms = min(fits, key=lambda f: f[0])
        k = _golden(rms, math.log(grid[i - 1]), math.log(grid[i + 1]))
        k_rms = rms(k)
    samples = sum(len(t) - SKIP for t, _, _ in logs)
    return BeltCalibration(stiffness=k, scan=[(float(g), v) for g, v in zip(grid, values)],
                           throws=throws, samples=samples, rms=k_rms, model_scale=float(scale),
                           scale_scan=sorted((float(sc), float(grid[j]), float(r)) for r, sc, j, _, _ in fits),
                           plant_belt=float(scenario.plant.belt_stiffness_Nm_per_rad))


def _cached_rms(ctl, params: dict, logs):
    """k -> the rms of obs_innovation with belt_stiffness = k (each k replayed once); inf where the
    FMU refuses the observer's model (a scaled rigid model it cannot carry)."""
    cache: dict = {}

    def rms(k: float) -> float:
        if k not in cache:
            try:
                cache[k] = _innovation_rms(ctl, {**params, "belt_stiffness": float(k)}, logs)
            except ControllerError:
                cache[k] = math.inf
        return cache[k]
    return rms


def _check_range_ends(ctl, params: dict, logs, grid, lo_hi) -> None:
    """The FMU must accept both ends of the range with the nominal model (ValueError naming the
    range and the FMU's reason otherwise)."""
    for end in (grid[-1], grid[0]):
        try:
            _innovation_rms(ctl, {**params, "belt_stiffness": float(end)}, logs[:1])
        except ControllerError as exc:
            why = [m for m in str(exc).splitlines() if "belt_stiffness" in m or "rotor2" in m]
            raise ValueError(f"calibrate_belt: stiffness_range = ({lo_hi[0]:g}, {lo_hi[1]:g}) N m/rad: "
                             f"the controller FMU refuses belt_stiffness = {end:.6g}"
                             + (f" ({why[0].strip()})" if why else "") + "; narrow the range") from None


def _softest_minimum(values) -> int | None:
    """Index of the softest interior local minimum within MIN_RATIO of the smallest interior local
    minimum (the aliased belt gives a second dip at a stiffer value, often falling on to the
    range's stiff end, which is no minimum); None when there is none."""
    minima = [j for j in range(1, len(values) - 1)
              if math.isfinite(values[j]) and values[j] <= values[j - 1] and values[j] < values[j + 1]]
    if not minima:
        return None
    best = min(values[j] for j in minima)
    return next(j for j in minima if values[j] <= MIN_RATIO * best)


TRUST_OBSERVER_OFF = 32     # trust_flags: the belt observer off or on its fallback (model_landing.h)


def _innovation_rms(ctl, params: dict, logs) -> float:
    """Replays each logged throw's encoder readings into the FMU with `params`; the rms of
    obs_innovation from sample SKIP to the release over all of them."""
    acc, n = 0.0, 0
    link = ctl.has_link_input and int(params.get("link_state_source", 0)) == 2
    for times, inputs, theta2 in logs:
        ctl.start_throw(params, inputs[0])
        for j in range(len(times)):
            ctl.sample(float(times[j]), inputs[j], float(theta2[j]) if link else 0.0)
            if j == 0 and int(ctl.get(["trust_flags"])[0]) & TRUST_OBSERVER_OFF:
                # the FMU does not refuse a model its observer cannot carry: it runs without it
                raise ControllerError(f"Parameter belt_stiffness = {params['belt_stiffness']:.6g}: "
                                      "the controller FMU's belt observer cannot model it with "
                                      "this rigid model (more than 32 RK4 substeps per sample, or "
                                      "no valid link inertia: it is off)")
            if j >= SKIP:
                v = ctl.get(["obs_innovation"])[0]
                acc += v * v
                n += 1
    return math.sqrt(acc / n)


def _golden(f, a: float, b: float) -> float:
    """The minimiser of f(exp(x)) on [a, b] by golden-section search (REFINE_ITERATIONS steps)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(math.exp(c)), f(math.exp(d))
    for _ in range(REFINE_ITERATIONS):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(math.exp(c))
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(math.exp(d))
    return math.exp(c) if fc <= fd else math.exp(d)


def write_calibrated(config, calibration: BeltCalibration, path: Path, fmu: str | Path | None = None) -> Path:
    """The complete settings of `config` with [controller] belt_stiffness = the calibrated value,
    written atomically to `path` (a scenario file for --config)."""
    import tomli_w
    scenario = checked_scenario(config, controller_fmu(2, fmu))
    tables = scenario.tables()
    tables["controller"]["belt_stiffness"] = float(calibration.stiffness)
    note = ""
    if calibration.model_scale != 1.0:
        note = (f"# the belt observer explained the encoders best with the nominal rigid model x"
                f"{calibration.model_scale:g}: the nominal model may be that far off (not changed here)\n")
    text = (f"# settings with the belt stiffness calibrated by `cosim calibrate-belt` "
            f"(from {scenario.source}; {calibration.throws} nominal throws)\n" + note + "\n"
            + tomli_w.dumps(tables))
    atomic_write(Path(path), lambda f: f.write(text.encode()))
    return Path(path)
