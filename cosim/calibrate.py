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
   throws; on a geometric grid the softest local minimum within MIN_RATIO of the smallest value,
   refined by golden-section search in log k between its neighbours.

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

SKIP = 10                    # samples at the start left out (the observer's transient)
MIN_RATIO = 1.25             # a local minimum counts if within this factor of the smallest
MAX_POINTS, MAX_THROWS = 64, 20
REFINE_ITERATIONS = 16       # golden-section steps: the bracket shrinks by 0.618 each
DEFAULT_RANGE = (20.0, 5000.0)


@dataclass
class BeltCalibration:
    stiffness: float                          # N m/rad, the value to give `belt_stiffness`
    scan: list = field(default_factory=list)  # (candidate N m/rad, rms of obs_innovation), the grid
    rms: float = math.nan                     # the rms at the chosen stiffness
    throws: int = 0
    samples: int = 0                          # samples per candidate that entered the rms
    plant_belt: float | None = None           # the scenario plant's own value (a check, not used)

    def report(self) -> str:
        lines = [f"belt stiffness from {self.throws} nominal throws ({self.samples} samples per "
                 f"candidate): {self.stiffness:.1f} N m/rad"]
        if self.plant_belt is not None:
            lines[0] += f" (the scenario's plant: {self.plant_belt:g})"
        lines.append("  candidate N m/rad   rms obs_innovation")
        rows = sorted([*self.scan, (self.stiffness, self.rms)])
        for k, r in rows:
            mark = "  <- chosen (refined)" if k == self.stiffness else ""
            lines.append(f"  {k:17.1f}   {r:.5f}{mark}")
        return "\n".join(lines)


def calibrate_belt(config=None, *, throws: int = 2, points: int = 15,
                   stiffness_range: tuple = DEFAULT_RANGE, fmu: str | Path | None = None,
                   fmi_version: int = 2) -> BeltCalibration:
    """The belt stiffness that best explains the encoders of `throws` nominal throws of the
    scenario's plant (module doc). config: a scenario (TOML path, tables dict, Scenario or None
    for the paper robot). ValueError naming the argument for settings out of range, and when the
    scan finds no minimum inside the range (the rms still falling at an end)."""
    from cosim import api, master, runner
    from cosim.scenario import check_number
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
    if errors:
        raise ValueError("calibrate_belt: " + "; ".join(errors))
    path = api.controller_fmu(fmi_version, fmu)
    scenario = api.scenario_of(config, path)
    params = scenario.controller_parameters({"mode": 0})
    if int(params.get("link_state_source", 1)) == 0:
        params["link_state_source"] = 1          # the observer must run to report its innovations
    logs = []
    with master.ControllerFMU(path) as ctl:
        for i in range(throws):
            r = master.run_throw(ctl, runner.make_plant(scenario, scenario.experiment.seed, i), params)
            rel = np.flatnonzero(r.column("release"))
            if rel.size == 0:
                raise RuntimeError(f"calibrate_belt: nominal throw {i} did not release; the scan needs "
                                   f"throws that reach the release")
            k_rel = int(rel[0])
            if k_rel <= SKIP + 5:
                raise RuntimeError(f"calibrate_belt: nominal throw {i} released at sample {k_rel}, too "
                                   f"early for a scan (needs more than {SKIP + 5})")
            inputs = np.column_stack([r.column(n) for n in master.INPUTS])[:k_rel + 1]
            logs.append((r.column("time")[:k_rel + 1], inputs, r.column("theta2")[:k_rel + 1]))
        cache: dict = {}

        def rms(k: float) -> float:
            if k not in cache:
                cache[k] = _innovation_rms(ctl, {**params, "belt_stiffness": float(k)}, logs)
            return cache[k]

        grid = np.geomspace(lo_hi[0], lo_hi[1], points)
        for end in (grid[-1], grid[0]):           # the FMU refuses a belt its observer cannot model
            try:
                rms(float(end))
            except master.ControllerError as exc:
                why = [m for m in str(exc).splitlines() if "belt_stiffness" in m or "rotor2" in m]
                raise ValueError(f"calibrate_belt: stiffness_range = ({lo_hi[0]:g}, {lo_hi[1]:g}) N m/rad: "
                                 f"the controller FMU refuses belt_stiffness = {end:.6g}"
                                 + (f" ({why[0].strip()})" if why else "") + "; narrow the range") from None
        values = [rms(float(k)) for k in grid]
        best = min(v for v in values if math.isfinite(v))
        i = next((j for j in range(1, points - 1)
                  if values[j] <= values[j - 1] and values[j] < values[j + 1]
                  and values[j] <= MIN_RATIO * best), None)
        if i is None:
            j = int(np.nanargmin(values))
            end = "low" if j == 0 else "high"
            raise ValueError(f"calibrate_belt: the innovations are smallest at the {end} end of "
                             f"stiffness_range = ({lo_hi[0]:g}, {lo_hi[1]:g}) N m/rad "
                             f"({grid[j]:.4g}); widen the range")
        k = _golden(rms, math.log(grid[i - 1]), math.log(grid[i + 1]))
    samples = sum(len(t) - SKIP for t, _, _ in logs)
    return BeltCalibration(stiffness=k, scan=[(float(g), v) for g, v in zip(grid, values)],
                           throws=throws, samples=samples, rms=cache[k],
                           plant_belt=float(scenario.plant.belt_stiffness_Nm_per_rad))


def _innovation_rms(ctl, params: dict, logs) -> float:
    """Replays each logged throw's encoder readings into the FMU with `params`; the rms of
    obs_innovation from sample SKIP to the release over all of them."""
    acc, n = 0.0, 0
    link = ctl.has_link_input and int(params.get("link_state_source", 0)) == 2
    for times, inputs, theta2 in logs:
        ctl.start_throw(params, inputs[0])
        for j in range(len(times)):
            ctl.sample(float(times[j]), inputs[j], float(theta2[j]) if link else 0.0)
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
    from cosim import api, master
    scenario = api.scenario_of(config, api.controller_fmu(2, fmu))
    tables = scenario.tables()
    tables["controller"]["belt_stiffness"] = float(calibration.stiffness)
    text = (f"# settings with the belt stiffness calibrated by `cosim calibrate-belt` "
            f"(from {scenario.source}; {calibration.throws} nominal throws)\n\n" + tomli_w.dumps(tables))
    master.atomic_write(Path(path), lambda f: f.write(text.encode()))
    return Path(path)
