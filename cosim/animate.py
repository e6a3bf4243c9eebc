"""An animation of a recorded throw (`cosim animate TRACE.csv`, `cosim throw --animate FILE`).

The trace is the only record of the motion: one row per 6 ms sample with the plant's true state
(cosim.trace.PLANT_COLUMNS) and the controller's outputs. Drawn per frame:

- the two links from the true angles theta1, theta2 (absolute), and the reference arm (qd1, qd2)
  as a dashed ghost;
- the timing belt from the motor-2 pulley at the shoulder to the elbow pulley; its twist
  (belt_twist = phi_m2 - theta2) as a red wedge at the elbow from link 2 to the motor side,
  exaggerated by a stated factor (BELT_EXAGGERATION, `--belt-exaggeration`);
- the hand closed on the object while it is held, open from the first sample after the actual
  release (release_instant: the instant the object left the hand);
- the object's flight to the plane x = x_e, the mark (x_e, y_e) and the hit point;
- a time stamp and the throw's target error e = y_e - y_hit.

The flight (cosim.trace_flight): the master stops stepping in the sample in which the object reaches the plane, so a trace's last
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
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.trace_flight import REQUIRED, Flight, Geometry, check_fits, check_trace, flight_of


DEFAULT_STRIDE, STRIDE_RANGE = 1, (1, 1000)


DEFAULT_DPI, DPI_RANGE = 80, (20, 300)


DEFAULT_FPS, FPS_RANGE = 25, (1, 50)


BELT_EXAGGERATION, EXAGGERATION_RANGE = 20.0, (1.0, 200.0)


MAX_FRAMES = 5000
WRITERS = {".gif": "pillow", ".mp4": "ffmpeg"}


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
