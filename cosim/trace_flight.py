"""A recorded trace read back: the settings it was run with (settings.toml or campaign.toml of its
run folder, X.settings.toml beside a `cosim throw --trace X.csv`), the geometry they give (link
lengths, mark, floor, gravity, drag), and the object's flight carried on from the trace's last
sample to the plane x = x_e and judged by the plant's own crossing function
(plant.arm.flight_event), so that the hit point is the plant's y_hit. The animation and the
report's flight figures use it."""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.campaign_file import parse_campaign, point_tables
from cosim.scenario import load_scenario, read_toml, SettingsError
from cosim.trace import read_trace

NO_RELEASE = "no release in this trace"
NO_PLANE = "object did not reach x = x_e"
# the trace columns the animation draws from
REQUIRED = ("time", "theta1", "theta2", "qd1", "qd2", "belt_twist", "hand_x", "hand_y", "object_x",
            "object_y", "object_xdot", "object_ydot", "released")
HAND_TOLERANCE_M = 1e-6       # the settings' link lengths must give the trace's hand position


@dataclass(frozen=True)
class Geometry:
    """What the drawing and the flight need from the run's settings (SI units)."""
    l1: float
    l2: float
    x_e: float
    y_e: float
    g: float
    Ts: float
    floor_y: float
    flight_time_max: float
    drag_k: float                 # 1/m, plant.arm.drag_constant (0 without air drag)
    source: str = ""

    @classmethod
    def of(cls, scenario) -> "Geometry":
        from plant.arm import drag_constant
        f, p = scenario.facts, scenario.plant
        return cls(float(f["link1_length_m"]), float(f["link2_length_m"]), float(f["mark_x_m"]),
                   float(f["mark_y_m"]), float(f["gravity_m_per_s2"]), float(f["sample_period_s"]),
                   float(p.floor_y_m), float(p.flight_time_max_s), drag_constant(p), scenario.source)


CAMPAIGN_TRACE = re.compile(r"^p(\d+)_")


def settings_beside(trace_path: str | Path) -> Path:
    """Where `cosim throw --trace X.csv` writes the throw's settings: X.settings.toml."""
    trace_path = Path(trace_path)
    return trace_path.with_name(trace_path.stem + ".settings.toml")


def find_settings(trace_path: str | Path) -> Path:
    """The settings of a trace: X.settings.toml beside X.csv (cosim throw --trace), else
    settings.toml or campaign.toml of the run folder it belongs to (RUN/traces/X.csv,
    RUN/traces/seed_S/X.csv of an experiment over seeds, or RUN/X.csv),
    else a FileNotFoundError that says to give --config."""
    trace_path = Path(trace_path)
    if settings_beside(trace_path).is_file():
        return settings_beside(trace_path)
    folders = [trace_path.parent]
    if trace_path.parent.name == "traces":                                  # RUN/traces/X.csv
        folders.insert(0, trace_path.parent.parent)
    elif trace_path.parent.parent.name == "traces":                         # RUN/traces/seed_S/X.csv
        folders.insert(0, trace_path.parent.parent.parent)
    for folder in folders:
        for name in ("settings.toml", "campaign.toml"):
            if (folder / name).is_file():
                return folder / name
    raise FileNotFoundError(f"no {settings_beside(trace_path).name}, settings.toml or campaign.toml next to "
                            f"{trace_path} (looked in "
                            f"{', '.join(str(f) for f in folders)}); give the run's settings with --config "
                            "(the link lengths, the mark and the floor come from them)")


def scenario_for_trace(trace_path: str | Path, config: str | Path | None = None):
    """The scenario a trace was run with: `config` if given, else the run folder's settings
    (find_settings). A campaign file gives the trace's point (its file name p00012_...)."""
    path = Path(config) if config is not None else find_settings(trace_path)
    if not path.is_file():
        raise FileNotFoundError(f"--config {path}: no such file")
    data = read_toml(path)
    if "campaign" not in data:
        return load_scenario(path)
    errors: list[str] = []
    spec = parse_campaign(data.pop("campaign"), errors)
    if errors:
        raise SettingsError(str(path), errors)
    m = CAMPAIGN_TRACE.match(Path(trace_path).name)
    if m is None or int(m.group(1)) >= len(spec.points):
        raise ValueError(f"{trace_path}: a campaign trace is named p<point>_<controller>_<throw>.csv with a point in "
                         f"[0, {len(spec.points) - 1}] of {path}; give the point's settings with --config")
    base = load_scenario(overrides=data)
    scenario = load_scenario(overrides=point_tables(base.tables(), spec.points[int(m.group(1))]))
    scenario.source = f"{path}, point {int(m.group(1))}"
    return scenario


def load_trace(path: str | Path):
    """A trace CSV (cosim.trace.read_trace), checked for the columns the animation draws from."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"trace not found: {path}")
    try:
        trace = read_trace(path)
    except ValueError as exc:
        raise ValueError(f"{path} is not a trace CSV of cosim (fmpy-style, `time` first): {exc}") from None
    check_trace(trace, str(path))
    return trace


def check_trace(trace, where: str = "the trace") -> None:
    missing = [c for c in REQUIRED if c not in trace.columns]
    if missing:
        raise ValueError(f"{where} lacks the columns {', '.join(missing)}; a trace of cosim's master has them "
                         "(cosim throw --trace, the traces/ of a run)")
    if len(trace.data) < 1:
        raise ValueError(f"{where} has no samples")


def check_fits(trace, geom: Geometry, where: str = "the trace") -> None:
    """The settings belong to the trace: the same sample period, and the link lengths give the
    trace's hand position."""
    t = trace.column("time")
    if len(t) > 1:
        dt = np.diff(t)
        if np.max(np.abs(dt - geom.Ts)) > 1e-9:
            raise ValueError(f"{where} is sampled every {float(np.median(dt)):g} s, the settings ({geom.source}) say "
                             f"sample_period_s = {geom.Ts:g} s; give the run's settings with --config")
    th1, th2 = trace.column("theta1"), trace.column("theta2")
    hx = geom.l1 * np.cos(th1) + geom.l2 * np.cos(th2)
    hy = geom.l1 * np.sin(th1) + geom.l2 * np.sin(th2)
    off = float(np.max(np.hypot(hx - trace.column("hand_x"), hy - trace.column("hand_y"))))
    if not off <= HAND_TOLERANCE_M:
        raise ValueError(f"the link lengths of the settings ({geom.source}: l1 = {geom.l1:g} m, l2 = {geom.l2:g} m) "
                         f"put the hand up to {off:.3g} m away from {where}'s hand_x, hand_y; give the run's "
                         "settings with --config")


@dataclass
class Flight:
    """The object's path after the release: the trace's samples, then (if the trace ends before
    the flight does) the path carried on from its last sample; how it ended."""
    outcome: str                          # hit, landed, away, timeout, held (no release in the trace)
    release_row: int | None = None        # first sample at which the object has left the hand
    release_instant: float = math.nan     # s, the instant it left (NaN: not recorded)
    t: np.ndarray = field(default_factory=lambda: np.empty(0))     # recorded flight samples
    x: np.ndarray = field(default_factory=lambda: np.empty(0))
    y: np.ndarray = field(default_factory=lambda: np.empty(0))
    carried: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))   # (t, x, y) after the trace, at Ts
    end: tuple | None = None              # (t, x, y) where the flight ended (hit: on the plane)
    end_carried: bool = False             # the end lies after the trace's last sample
    message: str | None = None

    @property
    def hit(self) -> tuple | None:
        return self.end if self.outcome == "hit" else None

    def target_error(self, geom: Geometry) -> float:
        return geom.y_e - self.end[2] if self.outcome == "hit" else math.nan

    def path(self) -> tuple[np.ndarray, np.ndarray]:
        """x, y of the whole flight: recorded, carried, the end point."""
        xs = [self.x, self.carried[:, 1]] + ([np.array([self.end[1]])] if self.end else [])
        ys = [self.y, self.carried[:, 2]] + ([np.array([self.end[2]])] if self.end else [])
        return np.concatenate(xs), np.concatenate(ys)


def _accel(v, g: float, k: float) -> np.ndarray:
    return np.array([0.0, -g]) - k * math.hypot(v[0], v[1]) * v


def _ballistic_step(p, v, h: float, g: float, k: float):
    """One RK4 step of the object's free flight (gravity, quadratic drag k |v| v); exact for k = 0."""
    a1 = _accel(v, g, k)
    v2 = v + 0.5 * h * a1
    a2 = _accel(v2, g, k)
    v3 = v + 0.5 * h * a2
    a3 = _accel(v3, g, k)
    v4 = v + h * a3
    a4 = _accel(v4, g, k)
    return p + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4), v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)


def _message(outcome: str, geom: Geometry, end, t_last: float) -> str | None:
    if outcome == "held":
        return f"{NO_RELEASE}:\nit ends at t = {t_last:.3f} s with the object in the hand"
    head = f"{NO_PLANE} = {geom.x_e:g} m:\n"
    if outcome == "landed":
        return head + f"it fell below the floor y = {geom.floor_y:g} m at x = {end[1]:.3f} m"
    if outcome == "away":
        return head + "it left the hand moving away from the plane"
    if outcome == "timeout":
        return head + f"still in the air {geom.flight_time_max:g} s after the release"
    return None


def flight_of(trace, geom: Geometry) -> Flight:
    """The flight of a trace's object (see the module docstring): every segment between two of its
    samples, and then between the carried-on samples, is judged by plant.arm.flight_event."""
    from plant.arm import flight_event
    t = trace.column("time")
    released = trace.column("released") > 0.5
    if not released.any():
        return Flight("held", message=_message("held", geom, None, float(t[-1])))
    k = int(np.argmax(released))
    instant = math.nan
    if "release_instant" in trace.columns and trace.column("release_instant")[k] >= 0:
        instant = float(trace.column("release_instant")[k])
    P = np.column_stack([trace.column("object_x"), trace.column("object_y")])
    V = np.column_stack([trace.column("object_xdot"), trace.column("object_ydot")])
    away = not (geom.x_e - P[k, 0]) * V[k, 0] > 0.0
    t_rel = instant if math.isfinite(instant) else float(t[k])
    fl = Flight("pending", release_row=k, release_instant=instant)
    outcome, end, n_rec = None, None, len(t)
    for i in range(k, len(t) - 1):
        event = flight_event(P[i], V[i], P[i + 1], V[i + 1], float(t[i]), float(t[i + 1] - t[i]), geom.x_e,
                             geom.floor_y, away)
        if event is not None:
            outcome, end, n_rec = event[0], (float(event[1]), float(event[2][0]), float(event[2][1])), i + 1
            break
        if t[i + 1] - t_rel > geom.flight_time_max:
            outcome, end, n_rec = "timeout", (float(t[i + 1]), float(P[i + 1, 0]), float(P[i + 1, 1])), i + 2
            break
    fl.t, fl.x, fl.y = t[k:n_rec], P[k:n_rec, 0], P[k:n_rec, 1]
    carried = []
    if outcome is None:      # the trace ends in the air: carry the flight on from its last sample
        p, v, t_last = P[-1].copy(), V[-1].copy(), float(t[-1])
        h = geom.Ts
        n_max = max(1, int(math.ceil((geom.flight_time_max - (t_last - t_rel)) / h)) + 2)   # the plant's own bound
        for j in range(n_max):
            t0 = t_last + j * h
            p1, v1 = _ballistic_step(p, v, h, geom.g, geom.drag_k)
            event = flight_event(p, v, p1, v1, t0, h, geom.x_e, geom.floor_y, away)
            if event is not None:
                outcome, end = event[0], (float(event[1]), float(event[2][0]), float(event[2][1]))
                break
            p, v = p1, v1
            carried.append((t0 + h, float(p[0]), float(p[1])))
            if t0 + h - t_rel > geom.flight_time_max:
                break
        if outcome is None:
            outcome, end = "timeout", carried.pop()
        fl.end_carried = True
    if outcome == "landed" and away:
        outcome = "away"
    fl.outcome, fl.end = outcome, end
    fl.carried = np.array(carried, dtype=float).reshape(-1, 3)
    fl.message = _message(outcome, geom, end, float(t[-1]))
    return fl
