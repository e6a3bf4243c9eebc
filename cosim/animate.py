"""An animation of a recorded throw (`cosim animate TRACE.csv`, `cosim throw --animate FILE`).

The trace is the only record of the motion: one row per 6 ms sample with the plant's true state
(cosim.master.PLANT_COLUMNS) and the controller's outputs. Drawn per frame:

- the two links from the true angles theta1, theta2 (absolute), and the reference arm (qd1, qd2)
  as a dashed ghost;
- the timing belt from the motor-2 pulley at the shoulder to the elbow pulley; its twist
  (belt_twist = phi_m2 - theta2) as a red wedge at the elbow from link 2 to the motor side,
  exaggerated by a stated factor (BELT_EXAGGERATION, `--belt-exaggeration`);
- the hand closed on the object while it is held, open from the first sample after the actual
  release (release_instant: the instant the object left the hand);
- the object's flight to the plane x = x_e, the mark (x_e, y_e) and the hit point;
- a time stamp and the throw's target error e = y_e - y_hit.

The master stops stepping in the sample in which the object reaches the plane, so a trace's last
row lies before the crossing (< 1 sample). The flight from the trace's last sample on is carried
ballistically (gravity and, with air_drag, the plant's drag law; RK4 at the sample period, exact
for the drag-free parabola) and every segment, recorded or carried, is judged by the plant's own
plant.arm.flight_event: the hit point is the Hermite crossing of the plane the plant computes
the target error with. A trace that never released, or whose object never reached the plane
(it fell below the floor, flew away from the plane or stayed in the air flight_time_max_s),
still animates, with that message on the figure and a warning (AnimationWarning).

The geometry (link lengths, mark, floor, gravity, sample period, drag) comes from the run's
settings: `scenario_for_trace` finds settings.toml (an experiment) or campaign.toml (a campaign:
the trace's point, from its file name) next to the traces folder, or takes --config.
"""
from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

DEFAULT_STRIDE, STRIDE_RANGE = 1, (1, 1000)
DEFAULT_DPI, DPI_RANGE = 80, (20, 300)
DEFAULT_FPS, FPS_RANGE = 25, (1, 50)
BELT_EXAGGERATION, EXAGGERATION_RANGE = 20.0, (1.0, 200.0)
MAX_FRAMES = 5000
WRITERS = {".gif": "pillow", ".mp4": "ffmpeg"}
NO_RELEASE = "no release in this trace"
NO_PLANE = "object did not reach x = x_e"
# the trace columns the animation draws from
REQUIRED = ("time", "theta1", "theta2", "qd1", "qd2", "belt_twist", "hand_x", "hand_y", "object_x",
            "object_y", "object_xdot", "object_ydot", "released")
HAND_TOLERANCE_M = 1e-6       # the settings' link lengths must give the trace's hand position


class AnimationWarning(UserWarning):
    """The trace animates, but not all of a throw is in it (no release, no hit)."""


def check_int(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise ValueError(f"{name} = {value!r} is out of range; allowed: an integer in [{lo}, {hi}]")
    return int(value)


def check_float(name: str, value, lo: float, hi: float) -> float:
    ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not lo <= value <= hi:
        raise ValueError(f"{name} = {value!r} is out of range; allowed: a number in [{lo:g}, {hi:g}]")
    return float(value)


def writer_for(path: str | Path, option: str = "--animate") -> str:
    """The matplotlib writer for the output file's suffix (pillow for .gif, ffmpeg for .mp4), or a
    ValueError naming the option, the value and what is allowed."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in WRITERS:
        raise ValueError(f"{option} {path}: unknown suffix {suffix or '(none)'!r}; allowed: .gif (written with "
                         "pillow) or .mp4 (written with ffmpeg, where it is installed)")
    name = WRITERS[suffix]
    from matplotlib import animation
    if not animation.writers.is_available(name):
        raise ValueError(f"{option} {path}: writing {suffix} needs {name}, which is not available here; allowed: "
                         f"{', '.join(s for s, w in WRITERS.items() if animation.writers.is_available(w))} "
                         "(install ffmpeg for .mp4)")
    return name


# --- geometry from the settings --------------------------------------------------------------------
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
    settings.toml or campaign.toml of the run folder it belongs to (RUN/traces/X.csv or RUN/X.csv),
    else a FileNotFoundError that says to give --config."""
    trace_path = Path(trace_path)
    if settings_beside(trace_path).is_file():
        return settings_beside(trace_path)
    folders = [trace_path.parent.parent, trace_path.parent] if trace_path.parent.name == "traces" \
        else [trace_path.parent]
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
    from cosim.scenario import SettingsError, load_scenario, read_toml
    path = Path(config) if config is not None else find_settings(trace_path)
    if not path.is_file():
        raise FileNotFoundError(f"--config {path}: no such file")
    data = read_toml(path)
    if "campaign" not in data:
        return load_scenario(path)
    from cosim.campaign import parse_campaign, point_tables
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
    """A trace CSV (cosim.master.read_trace), checked for the columns the animation draws from."""
    from cosim.master import read_trace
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


# --- the flight ------------------------------------------------------------------------------------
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


# --- frames ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Frame:
    t: float
    row: int                  # the trace row the arm is drawn from (the last one after the trace)
    phase: str                # "trace", "carried" (flight after the trace's last sample), "end"
    obj: tuple                # (x, y) of the object


def frames_of(trace, flight: Flight, stride: int) -> list[Frame]:
    """The frames: the trace's samples 0, stride, 2 stride, ... and its last one, then the flight
    after the trace's last sample at the same spacing, and the flight's end (the hit) if it lies
    after the trace's last sample."""
    t = trace.column("time")
    n = len(t)
    ox, oy = trace.column("object_x"), trace.column("object_y")
    rows = list(range(0, n, stride))
    if rows[-1] != n - 1:
        rows.append(n - 1)
    frames = [Frame(float(t[i]), i, "trace", (float(ox[i]), float(oy[i]))) for i in rows]
    if flight.end_carried:
        for j in range(stride - 1, len(flight.carried), stride):
            tc, xc, yc = flight.carried[j]
            frames.append(Frame(float(tc), n - 1, "carried", (float(xc), float(yc))))
        if flight.end is not None:
            frames.append(Frame(flight.end[0], n - 1, "end", (flight.end[1], flight.end[2])))
    return frames


def frame_count(trace, flight: Flight, stride: int) -> int:
    return len(frames_of(trace, flight, stride))


# --- drawing ---------------------------------------------------------------------------------------
def _arm(geom: Geometry, th1: float, th2: float):
    e = (geom.l1 * math.cos(th1), geom.l1 * math.sin(th1))
    h = (e[0] + geom.l2 * math.cos(th2), e[1] + geom.l2 * math.sin(th2))
    return [0.0, e[0], h[0]], [0.0, e[1], h[1]]


class Scene:
    """The figure of an animation and its artists; `draw(i)` shows frame i. The artists tests
    look at: hit_marker (the hit point, shown from the hit on), message (the stated message)."""

    def __init__(self, trace, geom: Geometry, *, stride: int = DEFAULT_STRIDE, fps: int = DEFAULT_FPS,
                 belt_exaggeration: float = BELT_EXAGGERATION, title: str = "", flight: Flight | None = None):
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle, Wedge
        self.trace, self.geom, self.stride = trace, geom, stride
        self.k_belt = belt_exaggeration
        self.flight = flight if flight is not None else flight_of(trace, geom)
        self.frames = frames_of(trace, self.flight, stride)
        c = {n: trace.column(n) for n in REQUIRED}
        self.c = c
        fl = self.flight
        R = 1.12 * (geom.l1 + geom.l2)
        self.fig = fig = plt.figure(figsize=(10.0, 4.6))
        self.ax_arm = a = fig.add_axes([0.04, 0.13, 0.36, 0.74])
        self.ax_fly = b = fig.add_axes([0.45, 0.13, 0.53, 0.74])
        # (a) the arm close up
        a.set(xlim=(-R, R), ylim=(-0.55 * R, 1.05 * R), aspect="equal", xlabel="x (m)", ylabel="y (m)")
        a.set_title("the arm (true state; dashed: the reference)", fontsize=9)
        a.grid(alpha=0.25)
        self.ghost, = a.plot([], [], "o--", color="0.35", lw=1.6, ms=4, mfc="none", zorder=6,
                             label="reference arm ($q_{d1}, q_{d2}$)")
        r = 0.09 * geom.l1
        self.r_pulley = r
        self.belt1, = a.plot([], [], "-", color="0.25", lw=1.2)
        self.belt2, = a.plot([], [], "-", color="0.25", lw=1.2, label="belt")
        self.pulley0 = a.add_patch(Circle((0, 0), r, fc="0.85", ec="0.25", lw=1.0, zorder=3))
        self.pulley1 = a.add_patch(Circle((0, 0), r, fc="0.85", ec="0.25", lw=1.0, zorder=3))
        self.arm, = a.plot([], [], "o-", color="C0", lw=4, ms=6, mfc="w", zorder=4, label="arm (true angles)")
        self.wedge = a.add_patch(Wedge((0, 0), 0.45 * geom.l2, 0, 0, fc="C3", alpha=0.35, ec="C3", zorder=5))
        self.twist_line, = a.plot([], [], "-", color="C3", lw=1.5, zorder=5,
                                  label=f"belt twist, drawn ×{belt_exaggeration:g}")
        self.fingers, = a.plot([], [], "-", color="k", lw=2.2, zorder=6, solid_capstyle="round")
        self.obj_a, = a.plot([], [], "o", color="C1", ms=7, zorder=7, label="object")
        self.hand_trail, = a.plot([], [], "-", color="C0", lw=0.6, alpha=0.5)
        a.legend(loc="lower right", fontsize=7, framealpha=0.8)
        self.arm_text = a.text(0.02, 0.98, "", transform=a.transAxes, va="top", fontsize=8, family="monospace")
        # (b) the flight
        xs_all = [0.0, geom.x_e, *fl.path()[0], -R, R]
        ys_all = [0.0, geom.y_e, *fl.path()[1], R]
        x_lo, x_hi = min(xs_all) - 0.15, max(xs_all) + 0.1
        y_lo, y_hi = min(ys_all + [-0.25 * R]) - 0.1, max(ys_all) + 0.15
        if y_lo - 0.3 <= geom.floor_y <= y_hi:
            y_lo = min(y_lo, geom.floor_y - 0.05)
            b.axhline(geom.floor_y, color="0.4", lw=1.0, label=f"floor y = {geom.floor_y:g} m")
        b.set(xlim=(x_lo, x_hi), ylim=(y_lo, y_hi), aspect="equal", xlabel="x (m)", ylabel="y (m)")
        b.set_title("the flight to the plane x = x_e", fontsize=9)
        b.grid(alpha=0.25)
        b.axvline(geom.x_e, ls="--", color="0.3", lw=1.0, label=f"plane x = x_e = {geom.x_e:g} m")
        b.plot([geom.x_e], [geom.y_e], "P", color="C2", ms=11, mec="k", zorder=5,
               label=f"mark ({geom.x_e:g}, {geom.y_e:g}) m")
        self.arm_b, = b.plot([], [], "-", color="C0", lw=2)
        self.trail, = b.plot([], [], "-", color="C1", lw=1.2, label="object's path")
        self.trail_carried, = b.plot([], [], ":", color="C1", lw=1.5, label="carried on after the trace")
        self.obj_b, = b.plot([], [], "o", color="C1", ms=6, zorder=6)
        hit = fl.hit
        self.hit_marker, = b.plot([hit[1]] if hit else [], [hit[2]] if hit else [], "X", color="C3", ms=11, mec="k",
                                  zorder=7, label="hit point")
        self.hit_label = b.text(hit[1] + 0.09 if hit else 0, hit[2] if hit else 0,
                                f"hit y = {hit[2]:.3f} m" if hit else "", fontsize=8, va="center", zorder=7)
        self.hit_label.set_visible(False)
        handles, _ = b.get_legend_handles_labels()
        proxy = Line2D([], [], ls="none", marker="X", color="C3", ms=9, mec="k", label="hit point")
        b.legend(handles=[h if h is not self.hit_marker else proxy for h in handles], loc="lower left",
                 fontsize=7, framealpha=0.8)
        self.hit_marker.set_visible(False)
        self.message = b.text(0.5, 0.97, fl.message or "", transform=b.transAxes, ha="center", va="top",
                              fontsize=9, color="C3", zorder=10,
                              bbox=dict(boxstyle="round", fc="w", ec="C3", alpha=0.9) if fl.message else None)
        self.message.set_visible(bool(fl.message))
        e = fl.target_error(geom)
        head = f"target error e = y_e − y_hit = {e:+.4f} m" if math.isfinite(e) else "no target error: no hit"
        fig.text(0.01, 0.975, (title + ": " if title else "") + head, fontsize=10, weight="bold", va="top")
        self.clock = fig.text(0.99, 0.975, "", fontsize=10, va="top", ha="right", family="monospace")
        slow = 1.0 / (fps * stride * geom.Ts)
        per = "one frame per sample" if stride == 1 else f"one frame per {stride} samples"
        fig.text(0.01, 0.015, f"{per} ({geom.Ts * 1e3:g} ms each), "
                 f"{fps} frames/s ({slow:.1f}x slower than real time); belt twist drawn ×{belt_exaggeration:g}; "
                 f"geometry from {Path(geom.source).name if geom.source else 'the settings'}",
                 fontsize=7, color="0.3")

    def __len__(self) -> int:
        return len(self.frames)

    def animated(self) -> list:
        """The artists a frame changes; everything else is the same in every frame."""
        return [self.ghost, self.belt1, self.belt2, self.pulley1, self.arm, self.wedge, self.twist_line,
                self.fingers, self.obj_a, self.hand_trail, self.arm_text, self.arm_b, self.trail,
                self.trail_carried, self.obj_b, self.hit_marker, self.hit_label, self.clock]

    def freeze(self, dpi: int) -> None:
        """Render what every frame shares (axes, ticks, legends, the mark, the static texts) once
        at `dpi` into an image behind the figure and hide it, so a frame draws only what changes
        (a frame then costs a few ms instead of 150 ms). Call before the first frame is saved."""
        moving = self.animated()
        shown = {id(a): a.get_visible() for a in moving}
        for a in moving:
            a.set_visible(False)
        self.fig.set_dpi(dpi)
        self.fig.canvas.draw()
        background = np.asarray(self.fig.canvas.buffer_rgba()).copy()
        for a in moving:
            a.set_visible(shown[id(a)])
        keep = {id(a) for a in moving}
        for ax in (self.ax_arm, self.ax_fly):
            for child in ax.get_children():
                if id(child) not in keep:
                    child.set_visible(False)
        for text in self.fig.texts:
            if id(text) not in keep:
                text.set_visible(False)
        self.fig.patch.set_visible(False)
        self.fig.figimage(background, 0, 0, origin="upper", zorder=-100)

    def draw(self, i: int) -> None:
        fr, c, g, fl = self.frames[i], self.c, self.geom, self.flight
        k = fr.row
        th1, th2 = float(c["theta1"][k]), float(c["theta2"][k])
        ax, ay = _arm(g, th1, th2)
        self.arm.set_data(ax, ay)
        self.arm_b.set_data(ax, ay)
        self.ghost.set_data(*_arm(g, float(c["qd1"][k]), float(c["qd2"][k])))
        # the belt: two runs tangent to the shoulder and elbow pulleys
        r, ex, ey = self.r_pulley, ax[1], ay[1]
        nx, ny = -math.sin(th1) * r, math.cos(th1) * r
        self.belt1.set_data([nx, ex + nx], [ny, ey + ny])
        self.belt2.set_data([-nx, ex - nx], [-ny, ey - ny])
        self.pulley1.center = (ex, ey)
        twist = float(c["belt_twist"][k])
        a2, a_m = math.degrees(th2), math.degrees(th2 + self.k_belt * twist)
        self.wedge.set_center((ex, ey))
        self.wedge.set_theta1(min(a2, a_m))
        self.wedge.set_theta2(max(a2, a_m))
        L = 0.45 * g.l2
        self.twist_line.set_data([ex, ex + L * math.cos(math.radians(a_m))], [ey, ey + L * math.sin(math.radians(a_m))])
        # the hand: fingers closed on the object while held, open once it has left
        released = fr.phase != "trace" or bool(c["released"][k] > 0.5)
        hx, hy = ax[2], ay[2]
        d = np.array([math.cos(th2), math.sin(th2)])
        nrm = np.array([-d[1], d[0]])
        f, spread = 0.12 * g.l2, (math.radians(40) if released else 0.0)
        xs, ys = [], []
        for s in (1, -1):
            base = np.array([hx, hy]) + s * 0.35 * f * nrm
            tip_dir = math.cos(spread) * d + s * math.sin(spread) * nrm
            tip = base + f * tip_dir
            xs += [base[0], tip[0], math.nan]
            ys += [base[1], tip[1], math.nan]
        self.fingers.set_data(xs, ys)
        upto = k + 1
        self.hand_trail.set_data(c["hand_x"][:upto], c["hand_y"][:upto])
        ox, oy = fr.obj
        if released and fr.phase == "trace":
            in_view = -1.5 * (g.l1 + g.l2) < ox < 1.5 * (g.l1 + g.l2)
            self.obj_a.set_data([ox] if in_view else [], [oy] if in_view else [])
        elif not released:
            self.obj_a.set_data([hx + 0.5 * f * d[0]], [hy + 0.5 * f * d[1]])   # between the fingers
        else:
            self.obj_a.set_data([], [])
        self.obj_b.set_data([ox], [oy])
        # the flight so far
        m = fl.t <= fr.t + 1e-12
        self.trail.set_data(fl.x[m], fl.y[m])
        if fr.phase == "trace" or not len(fl.t):
            self.trail_carried.set_data([], [])
        else:
            cm = fl.carried[:, 0] <= fr.t + 1e-12
            self.trail_carried.set_data([fl.x[-1], *fl.carried[cm, 1], *([ox] if fr.phase == "end" else [])],
                                        [fl.y[-1], *fl.carried[cm, 2], *([oy] if fr.phase == "end" else [])])
        at_end = fl.end is not None and fr.t >= fl.end[0] - 1e-12
        self.hit_marker.set_visible(bool(fl.hit) and at_end)
        self.hit_label.set_visible(bool(fl.hit) and at_end)
        # the texts
        if not released:
            state = "hand closed: object held"
        elif math.isfinite(fl.release_instant):
            state = f"hand open: released at {fl.release_instant:.4f} s"
        else:
            state = f"hand open: released in ({c['time'][fl.release_row - 1]:.3f}, {c['time'][fl.release_row]:.3f}] s" \
                if fl.release_row else "hand open"
        self.arm_text.set_text(f"{state}\nbelt twist {math.degrees(twist):+.2f}° (drawn ×{self.k_belt:g})")
        if fr.phase == "trace":
            clock = f"t = {fr.t:.3f} s  sample {k} of {len(c['time']) - 1}"
        elif fr.phase == "carried":
            clock = f"t = {fr.t:.3f} s  flight carried on after the trace"
        else:
            clock = f"t = {fr.t:.4f} s  " + ({"hit": "hit the plane", "landed": "on the floor", "away": "on the floor",
                                            "timeout": "flight timed out"}[fl.outcome])
        self.clock.set_text(clock)

    def close(self) -> None:
        import matplotlib.pyplot as plt
        plt.close(self.fig)


@dataclass
class Animation:
    """What `animate` wrote: the file, its frames, the flight (outcome, hit point, message)."""
    path: Path
    frames: int
    stride: int
    flight: Flight
    target_error: float


def animate(trace, geom: Geometry, out: str | Path, *, stride: int = DEFAULT_STRIDE, dpi: int = DEFAULT_DPI,
            fps: int = DEFAULT_FPS, belt_exaggeration: float = BELT_EXAGGERATION, title: str = "",
            option: str = "--animate") -> Animation:
    """Write the animation of `trace` (a ThrowResult or a trace read back) to `out` (.gif with
    pillow, .mp4 with ffmpeg), atomically. Every setting is checked before any drawing."""
    out = Path(out)
    writer_name = writer_for(out, option)
    stride = check_int("--stride", stride, *STRIDE_RANGE)
    dpi = check_int("--dpi", dpi, *DPI_RANGE)
    fps = check_int("--fps", fps, *FPS_RANGE)
    belt_exaggeration = check_float("--belt-exaggeration", belt_exaggeration, *EXAGGERATION_RANGE)
    check_trace(trace, title or "the trace")
    check_fits(trace, geom, title or "the trace")
    flight = flight_of(trace, geom)
    n = frame_count(trace, flight, stride)
    if n > MAX_FRAMES:
        need = stride
        while need < STRIDE_RANGE[1] and frame_count(trace, flight, need) > MAX_FRAMES:
            need = min(STRIDE_RANGE[1], need * 2)
        raise ValueError(f"--stride {stride} gives {n} frames; at most {MAX_FRAMES}: use --stride {need} or more "
                         f"(allowed {STRIDE_RANGE[0]} to {STRIDE_RANGE[1]})")
    if flight.message:
        warnings.warn(f"{title or 'the trace'}: {flight.message.replace(chr(10), ' ')}", AnimationWarning, stacklevel=2)
    from matplotlib import animation as mpl_animation
    scene = Scene(trace, geom, stride=stride, fps=fps, belt_exaggeration=belt_exaggeration, title=title,
                  flight=flight)
    writer = mpl_animation.writers[writer_name](fps=fps)
    tmp = out.with_name(f".{out.stem}.{os.getpid()}.tmp{out.suffix}")
    try:
        with writer.saving(scene.fig, str(tmp), dpi):
            scene.freeze(dpi)          # after the writer's setup (ffmpeg may round the figure to even pixels)
            for i in range(len(scene)):
                scene.draw(i)
                writer.grab_frame()
        os.replace(tmp, out)
    finally:
        scene.close()
        if tmp.exists():
            tmp.unlink()
    return Animation(out, n, stride, flight, flight.target_error(geom))
