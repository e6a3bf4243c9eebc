"""Every figure cosim draws, from rows, traces and maps (matplotlib, Agg, imported on first use):
Fig. 9 of a throw; the design maps of Figs. 4-7; an experiment's errors per throw and a run's
flight paths; a campaign's maps over its grid and its errors per throw."""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cosim import trajectory as P
from cosim.controller_fmu import ESTIMATES
from cosim.files import atomic_write
from cosim.maps import STATUS_TORQUE, WEIGHTS, Maps, compute_maps
from cosim.tables import LABELS, PAPER_TABLE1, SERIES

if TYPE_CHECKING:
    from cosim.campaign_file import CampaignSpec

COLOURS = {"nominal": "C0", "paper": "C3", "proposed": "C2", "adaptive": "C1"}


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def preload() -> None:
    """Import what drawing and writing the reports need (matplotlib with Agg, pyarrow), e.g. in
    a thread while worker processes throw (cosim.executor.execute's `prepare`), so the reports
    after the last throw do not wait for the imports."""
    _pyplot()
    import pyarrow.parquet  # noqa: F401 - cosim.store.write_parquet's


def _savefig(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110))
    plt.close(fig)
    return path


def fig9(trace, row: dict, params: dict | None, path: str | Path):
    """(a) reference (dotted) and measured (solid) angles with the planned (dotted) and actual
    (solid) release times; (b) the estimates normalised by their initial values; (c) the modified
    release time t_R against time, the actual release marked. `trace`: a ThrowResult (or the
    trace read back with cosim.trace.read_trace); `row`: the throw's row (release times, index)."""
    plt = _pyplot()
    r = trace
    planned, released = row["planned_release_s"], row["release_s"]
    params = params or {}
    t = r.column("time")
    fig, ax = plt.subplots(3, 1, figsize=(7.5, 10), constrained_layout=True)
    a = ax[0]
    for j, color in ((1, "C0"), (2, "C1")):
        a.plot(t, r.column(f"qd{j}"), ":", color=color, label=f"reference $\\theta_{{d{j}}}$")
        a.plot(t, r.column(f"theta{j}_m"), "-", color=color, label=f"measured $\\theta_{j}$ (motor encoder)")
    a.axvline(planned, ls=":", color="k", label=f"planned release {planned:.3f} s")
    a.axvline(released, ls="-", color="k", label=f"actual release {released:.4f} s")
    a.set(xlabel="time (s)", ylabel="angle (rad)", title=f"(a) arm angles, proposed controller, throw {row['throw'] + 1}")
    a.legend(fontsize=8, loc="best")

    b = ax[1]
    for name in ESTIMATES:
        col = r.column(name)
        init = col[0]
        b.plot(t, col / init if init else col, label=name)
    b.axvline(released, ls="-", color="k", lw=0.8)
    b.set(xlabel="time (s)", ylabel="estimate / initial value", title="(b) estimated parameters, normalised")
    b.legend(fontsize=7, ncol=2, loc="best")

    c = ax[2]
    # t_R from the opening of the modification window until the release
    n_before = params.get("n_mod_before", 4)
    window = (t >= planned - n_before * (t[1] - t[0]) - 1e-9) & (t <= released + 1e-9)
    c.step(t[window], r.column("t_R")[window], where="post", marker=".", label="release time $t_R$")
    c.plot([released], [released], "ko", label="actual release")
    c.axhline(planned, ls=":", color="k", label="planned release time")
    lo = planned - 0.06
    c.set(xlim=(lo, planned + 0.06), xlabel="time (s)", ylabel="$t_R$ (s)",
          title="(c) modified release time")
    c.legend(fontsize=8, loc="best")
    atomic_write(Path(path), lambda f: fig.savefig(f, format="png", dpi=120))
    plt.close(fig)


_STATUS_STYLE = [  # (status, colour, label)
    (P.STATUS_UNREACHABLE, "#dde6f3", "unreachable (|p_r| >= l1 + l2 or stretched arm)"),
    (P.STATUS_NO_SOLUTION, "#d9d9d9", "no real solution of Eq. 18 (t_f > 0)"),
    (P.STATUS_CONTRADICTS_TIMING, "#7f7f7f", "solution contradicts timing"),
    (STATUS_TORQUE, "#f4b183", "throwable, torque above tau_max"),
    (P.STATUS_OK, "#ffffff", "throwable"),
]


def _frame(ax, maps: Maps, title: str):
    c = maps.config
    r = c.l1 + c.l2
    a = np.linspace(0, np.pi, 200)
    ax.plot(r * np.cos(a), r * np.sin(a), color="k", lw=0.6)
    ax.plot(0, 0, "ks", ms=4)
    ax.set_xlim(-r, r)
    ax.set_ylim(0, r)
    ax.set_aspect("equal")
    ax.set_xlabel("x_r [m]")
    ax.set_ylabel("y_r [m]")
    ax.set_title(title, fontsize=9)
    ax.annotate(f"mark [{c.x_e:g}, {c.y_e:g}] m", xy=(-r, c.y_e), xytext=(-r + 0.02, c.y_e + 0.02),
                fontsize=7, arrowprops=dict(arrowstyle="<-", lw=0.6))


def _setting(maps: Maps) -> str:
    c = maps.config
    return f"t_t = {c.t_t:g} s, t_c = {c.t_c:g} s"


def _domain(ax, maps: Maps, torque_hatched=False):
    """Grey background: the non-throwable parts, as in Fig. 4; torque region coloured or hatched."""
    from matplotlib.colors import ListedColormap
    order = [s for s, _, _ in _STATUS_STYLE]
    idx = np.vectorize(order.index)(maps.status)
    colours = [col for _, col, _ in _STATUS_STYLE]
    if torque_hatched:
        colours[order.index(STATUS_TORQUE)] = "#ffffff"
    ax.pcolormesh(maps.x, maps.y, idx, cmap=ListedColormap(colours), vmin=-0.5,
                  vmax=len(order) - 0.5, shading="nearest")
    if torque_hatched and np.any(maps.status == STATUS_TORQUE):
        ax.contourf(maps.x, maps.y, (maps.status == STATUS_TORQUE).astype(float), levels=[0.5, 1.5],
                    colors="none", hatches=["////"])
        ax.contour(maps.x, maps.y, (maps.status == STATUS_TORQUE).astype(float), levels=[0.5],
                   colors="#c55a11", linewidths=0.6)


def figure4(maps: Maps, path):
    plt = _pyplot()
    from matplotlib.patches import Patch
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    _domain(ax, maps)
    ax.contour(maps.x, maps.y, maps.status == P.STATUS_OK, levels=[0.5], colors="k", linewidths=0.8)
    _frame(ax, maps, f"Fig. 4: throwable domain ({_setting(maps)}, tau_max = "
               f"{maps.config.tau_max[0]:g}/{maps.config.tau_max[1]:g} N m)")
    ax.legend(handles=[Patch(facecolor=col, edgecolor="k", lw=0.4, label=lab)
                       for s, col, lab in _STATUS_STYLE],
              fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _contour_map(maps: Maps, values, levels, path, title, label, mark_min=False):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    _domain(ax, maps, torque_hatched=True)
    v = np.where(np.isin(maps.status, (P.STATUS_OK, STATUS_TORQUE)), values, np.nan)
    cs = ax.contour(maps.x, maps.y, v, levels=levels, cmap="viridis", linewidths=0.8)
    ax.clabel(cs, fontsize=6, fmt="%g")
    title += "; hatched: torque above tau_max"
    if mark_min:
        iy, ix = maps.argmin_w_max()
        ax.plot(maps.x[ix], maps.y[iy], "ko", ms=6)
        ax.annotate(f"min {values[iy, ix]:.2f} {label}", (maps.x[ix], maps.y[iy]),
                    xytext=(5, -12), textcoords="offset points", fontsize=7)
    _frame(ax, maps, title)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _levels(values, feasible, n=10):
    v = values[feasible & np.isfinite(values)]
    lo, hi = np.nanmin(v), np.nanpercentile(v, 98)
    from matplotlib.ticker import MaxNLocator
    lev = MaxNLocator(nbins=n).tick_values(lo, hi)
    return lev[(lev > lo) & (lev <= hi)]


def figure5(maps, path):
    _contour_map(maps, maps.w_max, _levels(maps.w_max, maps.feasible), path,
                 f"Fig. 5: max joint speed max(|w1|, |w2|) [rad/s] ({_setting(maps)})", "rad/s",
                 mark_min=True)


def figure6a(maps, path):
    _contour_map(maps, maps.e_pos, _levels(maps.e_pos, maps.feasible), path,
                 f"Fig. 6a: worst |e_y| [m], release position shifted {maps.config.shift:g} m "
                 f"(16 directions)\n({_setting(maps)}, release velocity kept)", "m")


def figure6b(maps, path):
    s = maps.config.vel_scale
    _contour_map(maps, maps.e_vel, _levels(maps.e_vel, maps.feasible), path,
                 f"Fig. 6b: worst |e_y| [m], release velocity components scaled by "
                 f"{1 - s:g}/1/{1 + s:g}\n({_setting(maps)}, release position kept)", "m")


def figure7(maps_list, weights, path):
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(maps_list), figsize=(6.0 * len(maps_list), 3.9), squeeze=False)
    for ax, maps in zip(axes[0], maps_list):
        _domain(ax, maps, torque_hatched=True)
        pts = [maps.choose(w) for w in weights]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "k-", lw=0.5)
        for w, (x, y, _) in zip(weights, pts):
            ax.plot(x, y, "o", ms=5, label=f"w = {w:g}: [{x:.3f}, {y:.3f}]")
        _frame(ax, maps, f"Fig. 7: release point = argmin J ({_setting(maps)})")
        ax.legend(fontsize=6, loc="lower left")
    fig.suptitle("J = w e_norm + (1 - w) w_norm, each criterion normalised to [0, 1] by its min and max "
                 "over the feasible domain; e_norm = mean of the normalised Fig. 6a and 6b errors",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


MAX_FLIGHTS = 200            # flight paths drawn in flights.png
MAX_PLOTTED_THROWS = 50_000  # throws drawn in errors.png of a campaign


def flights_figure(flights: list, geoms, path: Path, note: str = "") -> Path:
    """The flight paths of throws (label, controller, cosim.animate.Flight) with the plane, the
    mark and each hit point; `geoms`: the cosim.trace_flight.Geometry of the throws (one, or one per
    point of a campaign: each distinct mark is drawn)."""
    geoms = list(geoms) if isinstance(geoms, (list, tuple)) else [geoms]
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.2), constrained_layout=True)
    seen = set()
    for label, controller, fl in flights:
        xs, ys = fl.path()
        colour = COLOURS.get(controller, "C4")
        ax.plot(xs, ys, "-", color=colour, lw=0.9, alpha=0.75,
                label=controller if controller not in seen else None)
        seen.add(controller)
        if fl.hit:
            ax.plot([fl.hit[1]], [fl.hit[2]], "x", color=colour, ms=6)
        elif fl.end is not None:
            ax.plot([fl.end[1]], [fl.end[2]], "v", color=colour, ms=6)
    for x_e in sorted({g.x_e for g in geoms}):
        ax.axvline(x_e, ls="--", color="0.3", lw=1.0, label=f"plane x = x_e = {x_e:g} m")
    for x_e, y_e in sorted({(g.x_e, g.y_e) for g in geoms}):
        ax.plot([x_e], [y_e], "P", color="k", ms=11, mfc="gold", label=f"mark ({x_e:g}, {y_e:g}) m")
    r = max(g.l1 + g.l2 for g in geoms)
    ax.plot([0], [0], "ks", ms=5, label="shoulder")
    ax.add_patch(plt.Circle((0, 0), r, fill=False, ls=":", color="0.6", lw=0.8))
    ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
           title="flight paths from the release to the plane (x: hit point; v: ended without a hit)" + note)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    return _savefig(fig, path)


def experiment_errors_figure(rows, n_throws: int, path: Path) -> Path:
    """Measured (and predicted) target error per throw number for each controller, with the
    paper's Table 1 values; refused throws marked."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 4.2), constrained_layout=True)
    x = np.arange(1, n_throws + 1)
    ax.plot(x[:len(PAPER_TABLE1["nominal"])], PAPER_TABLE1["nominal"][:n_throws], ":", color="C0", alpha=0.6,
            label="paper, nominal (Table 1)")
    ax.plot(x[:len(PAPER_TABLE1["proposed_measured"])], PAPER_TABLE1["proposed_measured"][:n_throws], ":",
            color="C3", alpha=0.6, label="paper, proposed measured (Table 1)")
    by = {(r["controller"], r["throw"]): r for r in rows}
    refused_y = None
    for name in SERIES:
        e = np.array([by[(name, i)]["target_error_m"] if (name, i) in by else math.nan for i in range(n_throws)],
                     dtype=float)
        if np.isfinite(e).any():
            ax.plot(x, e, "o-", color=COLOURS[name], ms=4, lw=1.2, label=f"{LABELS[name]}, measured")
        if name != "nominal":
            p = np.array([by[(name, i)]["predicted_error_m"] if (name, i) in by else math.nan
                          for i in range(n_throws)], dtype=float)
            if np.isfinite(p).any():
                ax.plot(x, p, "o", mfc="none", color=COLOURS[name], ms=6, label=f"{LABELS[name]}, predicted")
        ref = [i + 1 for i in range(n_throws) if by.get((name, i), {}).get("flight_status") == "refused"]
        if ref:
            refused_y = refused_y if refused_y is not None else 0.0
            ax.plot(ref, [refused_y] * len(ref), "v", color=COLOURS[name], ms=9, mec="k",
                    label=f"{LABELS[name]}: refused (plotted at 0)")
    ax.axhline(0, color="k", lw=0.8)
    ax.set(xlabel="throw number", ylabel="target error e = y_e - y_hit (m)",
           title="target error per throw (estimates carried from throw to throw)")
    ax.set_xticks(x)
    _clip_to_measured(ax, rows)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _savefig(fig, path)


def _clip_to_measured(ax, rows) -> None:
    """The y range of the measured errors (and the paper's); a predicted error beyond it is drawn
    at the edge with its value written beside it."""
    ys = [r["target_error_m"] for r in rows] + PAPER_TABLE1["nominal"] + PAPER_TABLE1["proposed_measured"]
    ys = np.array([y for y in ys if y is not None and math.isfinite(y)] + [0.0])
    pad = 0.08 * max(float(ys.max() - ys.min()), 0.05)
    lo, hi = float(ys.min()) - pad, float(ys.max()) + pad
    for line in ax.get_lines():
        xd, yd = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        for xv, yv in zip(xd, yd):
            if np.isfinite(yv) and not lo <= yv <= hi:
                edge = hi if yv > hi else lo
                ax.annotate(f"{yv:+.2f} (off scale)", (xv, edge), xytext=(4, -10 if yv > hi else 4),
                            textcoords="offset points", fontsize=7, color=line.get_color())
                ax.plot([xv], [edge], "^" if yv > hi else "v", color=line.get_color(), ms=6)
    ax.set_ylim(lo, hi)


def campaign_errors_figure(rows, spec, path: Path, total: int | None = None) -> Path:
    """Each throw's target error over the point number, one colour per controller: the first
    MAX_PLOTTED_THROWS of `rows` (dicts with point, controller, target_error_m) of the campaign's
    `total` (default: len(rows))."""
    total = len(rows) if total is None else total
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.2), constrained_layout=True)
    shown = rows[:MAX_PLOTTED_THROWS]
    nc = max(len(spec.controllers), 1)
    for j, c in enumerate(spec.controllers):
        rs = [r for r in shown if r["controller"] == c]
        px = np.array([r["point"] + (j - (nc - 1) / 2) * 0.5 / nc for r in rs], dtype=float)
        e = np.array([r["target_error_m"] for r in rs], dtype=float)
        ok = np.isfinite(e)
        ax.plot(px[ok], e[ok], ".", color=COLOURS.get(c, f"C{j + 4}"), ms=4, label=c)
        if (~ok).any():
            ax.plot(px[~ok], np.zeros((~ok).sum()), "v", color=COLOURS.get(c, f"C{j + 4}"), ms=7, mec="k",
                    label=f"{c}: refused or no hit (plotted at 0)")
    ax.axhline(0, color="k", lw=0.8)
    note = f" (the first {min(len(shown), MAX_PLOTTED_THROWS)} of {total} throws)" if total > len(shown) else ""
    ax.set(xlabel="point number", ylabel="target error e = y_e - y_hit (m)",
           title=f"target error of every throw, by point{note}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _savefig(fig, path)


def campaign_maps(summary: list[dict], spec: CampaignSpec, folder: Path) -> list[Path]:
    """For a 1-key grid a line plot, for a 2-key grid a heat map per controller, of mean |e| and
    of the share within 5 cm. Other campaigns get no figure."""
    if spec.kind != "grid" or len(spec.keys) not in (1, 2):
        return []
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    quantities = (("mean_abs_m", "mean |e| (m)"), ("share_within_5cm", "share within 5 cm"))
    if len(spec.keys) == 1:
        key = spec.keys[0]
        xs = list(dict.fromkeys(p[key] for p in spec.points))
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
        for ax, (q, label) in zip(axes, quantities):
            by = {}
            for s in summary:
                by.setdefault((s["controller"], s[key]), s[q])      # the first point with that value
            for c in spec.controllers:
                ys = [by[(c, x)] for x in xs]
                ax.plot(_numeric(xs), ys, "o-" if len(xs) <= MAX_MARKED else "-", label=c)
            ax.set(xlabel=key, ylabel=label)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        path = folder / "campaign.png"
        atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=120))
        plt.close(fig)
        return [path]
    kx, ky = spec.keys
    xs = list(dict.fromkeys(p[kx] for p in spec.points))
    ys = list(dict.fromkeys(p[ky] for p in spec.points))
    for q, label in quantities:
        fig, axes = plt.subplots(1, len(spec.controllers), figsize=(4.8 * len(spec.controllers), 4),
                                 constrained_layout=True, squeeze=False)
        grids = {}
        ix_of, iy_of = {x: i for i, x in reversed(list(enumerate(xs)))}, {y: i for i, y in reversed(list(enumerate(ys)))}
        for c in spec.controllers:
            grids[c] = np.full((len(ys), len(xs)), np.nan)
        for s in summary:
            if s["controller"] in grids:
                grids[s["controller"]][iy_of[s[ky]], ix_of[s[kx]]] = s[q]
        finite = [g[np.isfinite(g)] for g in grids.values()]
        vals = np.concatenate(finite) if finite else np.array([])
        vmin, vmax = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 1.0)
        for ax, c in zip(axes[0], spec.controllers):   # one colour scale for all controllers
            grid = grids[c]
            im = ax.imshow(grid, origin="lower", aspect="auto", vmin=vmin, vmax=vmax,
                           cmap="viridis_r" if q == "mean_abs_m" else "viridis")
            if grid.size <= MAX_ANNOTATED:      # the value in each cell, while they can be read
                for (iy, ix), v in np.ndenumerate(grid):
                    ax.text(ix, iy, "n/a" if not np.isfinite(v) else (f"{v:.3f}" if q == "mean_abs_m" else f"{v:.0%}"),
                            ha="center", va="center", fontsize=7, color="k",
                            bbox=dict(boxstyle="round,pad=0.15", fc="w", ec="none", alpha=0.7))
            tx, ty = range(0, len(xs), -(-len(xs) // MAX_TICKS)), range(0, len(ys), -(-len(ys) // MAX_TICKS))
            ax.set_xticks(list(tx), [_tick(xs[i]) for i in tx])
            ax.set_yticks(list(ty), [_tick(ys[i]) for i in ty])
            ax.set(xlabel=kx, ylabel=ky, title=f"{c}: {label}")
            fig.colorbar(im, ax=ax, shrink=0.8)
        path = folder / f"{q}.png"
        atomic_write(path, lambda f, fig=fig: fig.savefig(f, format="png", dpi=120))
        plt.close(fig)
        paths.append(path)
    return paths


MAX_MARKED = 200          # points of a 1-key grid drawn with a marker each
MAX_ANNOTATED = 400      # cells of a 2-key map with their value written in
MAX_TICKS = 30           # tick labels per axis of a 2-key map


def _tick(v) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) else str(v)


def _numeric(xs):
    return xs if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs) else [str(x) for x in xs]


def write_plan_figures(maps: Maps, out, fig7_t_t, config_for) -> None:
    """Figs. 4-7 of `cosim plan` into the folder `out`; Fig. 7 has a panel per t_t of `fig7_t_t`
    (config_for(t_t): the DesignConfig of that panel; `maps` serves its own t_t)."""
    os.makedirs(out, exist_ok=True)
    figure4(maps, os.path.join(out, "fig4_domain.png"))
    figure5(maps, os.path.join(out, "fig5_max_joint_speed.png"))
    figure6a(maps, os.path.join(out, "fig6a_error_position.png"))
    figure6b(maps, os.path.join(out, "fig6b_error_velocity.png"))
    panels = []
    for tt in fig7_t_t:
        try:
            panels.append(maps if tt == maps.config.t_t else compute_maps(config_for(tt)))
        except ValueError as exc:
            print(f"  Fig. 7: no panel for t_t = {tt:g} s: {exc}")
    if panels:
        figure7(panels, WEIGHTS, os.path.join(out, "fig7_release_points.png"))


PLOT_DEFAULT = (("theta1", "qd1"), ("theta2", "qd2"), ("tau1", "tau2"), ("e_y_pred",))
MAX_PANELS = 16


def plot_result(result, names=None, filename: str | Path | None = None):
    """A figure of a throw (a ThrowResult, or a trace read back), like fmpy's `plot_result`: one
    panel per entry of `names` over time (an entry is a column name or a tuple of names drawn in one
    panel; default: the angles with their references, the torques, the predicted error), the
    release marked, and the object's path. Written to `filename` (PNG, atomically) if given;
    returns the matplotlib Figure either way."""
    groups = PLOT_DEFAULT if names is None else [(n,) if isinstance(n, str) else tuple(n) for n in names]
    if not 1 <= len(groups) <= MAX_PANELS:
        raise ValueError(f"names: {len(groups)} panels; allowed 1 to {MAX_PANELS}")
    missing = [n for g in groups for n in g if n not in result.columns]
    if missing:
        raise ValueError(f"names: no column {', '.join(map(repr, missing))} in the result; it has "
                         f"{', '.join(result.columns[:12])}, ... ({len(result.columns)} columns)")
    import matplotlib.pyplot as plt
    t = result.column("time")
    units = dict(zip(result.columns, result.units))
    fig, axes = plt.subplots(len(groups) + 1, 1, figsize=(8, 2.1 * (len(groups) + 1)), constrained_layout=True,
                             squeeze=False)
    rel = result.column("release") > 0.5 if "release" in result.columns else np.zeros(len(t), bool)
    for ax, group in zip(axes[:-1, 0], groups):
        for n in group:
            ax.plot(t, result.column(n), "--" if n.startswith("qd") else "-", label=n, lw=1.2)
        if rel.any():
            ax.axvline(t[int(np.argmax(rel))], color="k", lw=0.8, ls=":", label="release")
        ax.set_ylabel(", ".join(f"{n} [{units.get(n) or '-'}]" for n in group), fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-2, 0].set_xlabel("time (s)")
    ax = axes[-1, 0]
    if {"object_x", "object_y", "hand_x", "hand_y"} <= set(result.columns):
        ax.plot(result.column("hand_x"), result.column("hand_y"), "-", color="0.5", lw=1, label="hand")
        ax.plot(result.column("object_x"), result.column("object_y"), "-", color="C3", lw=1.2, label="object")
        ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    else:
        ax.set_axis_off()
    err = getattr(result, "target_error", math.nan)
    if isinstance(err, float) and math.isfinite(err):
        fig.suptitle(f"target error e = {err:+.4f} m", fontsize=10)
    if filename is not None:
        atomic_write(Path(filename), lambda f: fig.savefig(f, format="png", dpi=110))
    return fig
