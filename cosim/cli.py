"""The `cosim` command line: a thin layer over the library (cosim.api, cosim.maps, cosim.fmus).

    cosim build        build the FMUs
    cosim throw        one throw, its trace and its target error
    cosim experiment   the paper experiment: Table 1, Fig. 9, traces, report.html
    cosim campaign     many throws over plants, disturbances and designs (Parquet results, report.html)
    cosim animate      an animation of a recorded throw (GIF, or MP4 with ffmpeg)
    cosim plan         the trajectory design maps and the release point for a mark

Each subcommand is a pair (add its arguments, run it) in the table SUBCOMMANDS below.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_ERROR, EXIT_SIGINT, EXIT_SIGTERM = 2, 130, 143


# --- build ---------------------------------------------------------------------------------------
def add_build(p):
    p.add_argument("--force", action="store_true", help="rebuild even when the FMU is up to date")
    p.add_argument("--fmi", choices=("2", "3", "both"), default="both", help="FMI version(s) to build (default: both)")
    p.add_argument("--out", type=Path, default=None, help="FMU file to write, with --fmi 2 or 3; only that "
                   "controller FMU is built (default: fmus/ThrowController.fmu and fmus/ThrowController3.fmu, "
                   "then fmus/ThrowingArm.fmu and fmus/ThrowingRobot.ssp)")
    p.add_argument("--cc", default=None, help="C compiler command (default: $CC or cc)")
    p.add_argument("-v", "--verbose", action="store_true", help="print the compiler command")


def cmd_build(args) -> int:
    from cosim.fmus import build_fmu, FMI_VERSIONS
    versions = FMI_VERSIONS if args.fmi == "both" else (int(args.fmi),)
    if args.out is not None and len(versions) > 1:
        raise ValueError("--out needs --fmi 2 or --fmi 3")
    if args.out is not None:
        _writable_file(args.out, "--out")
    for v in versions:
        print(build_fmu(force=args.force, out=args.out, cc=args.cc, verbose=args.verbose, fmi_version=v))
    if args.out is None:
        from cosim.ssp import build_plant, build_ssp
        plant = build_plant(force=args.force)
        print(plant)
        print(build_ssp(controller_fmu=build_fmu(cc=args.cc, fmi_version=2), plant_fmu=plant))
    return 0


# --- throw and experiment ------------------------------------------------------------------------
def _common(p):
    p.add_argument("--config", metavar="TOML", help="scenario file; keys not given keep the paper defaults")
    p.add_argument("--seed", type=int, help="seed of the disturbance model (overrides [experiment] seed)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="run the controller FMU for FMI 2.0 (fmus/ThrowController.fmu) or 3.0 (ThrowController3.fmu)")


def add_throw(p):
    from cosim.presets import PRESETS
    _common(p)
    p.add_argument("--controller", choices=list(PRESETS), default="proposed",
                   help="nominal compensator, adaptive only, the paper's proposed controller, or ours (default)")
    p.add_argument("--throw-index", type=int, default=None,
                   help="use the disturbance realisation of this throw (default: undisturbed); with --throws, "
                        "of the first throw, then the next ones")
    p.add_argument("--throws", type=int, default=1,
                   help="a carried series of N throws, 1 to 1000, each starting from the estimates and the "
                        "landing state the previous one left (one line per throw; default 1)")
    p.add_argument("--trace", metavar="CSV", help="trace file to write, with its units (CSV.units.json) and the "
                   "settings of the throw (CSV.settings.toml) beside it (default: no trace file); with "
                   "--throws, of the last throw")
    p.add_argument("--animate", metavar="FILE", type=Path,
                   help="write an animation of the throw: .gif (pillow) or .mp4 (needs ffmpeg)")
    _animation_options(p)


def _animation_options(p):
    from cosim import animate as a
    p.add_argument("--stride", type=int, default=a.DEFAULT_STRIDE,
                   help=f"one frame per STRIDE samples, {a.STRIDE_RANGE[0]} to {a.STRIDE_RANGE[1]} "
                        f"(default {a.DEFAULT_STRIDE}: every 6 ms sample); at most {a.MAX_FRAMES} frames")
    p.add_argument("--dpi", type=int, default=a.DEFAULT_DPI,
                   help=f"resolution of the frames, {a.DPI_RANGE[0]} to {a.DPI_RANGE[1]} (default {a.DEFAULT_DPI}: "
                        "800 x 368 pixels)")
    p.add_argument("--fps", type=int, default=a.DEFAULT_FPS,
                   help=f"frames per second of the file, {a.FPS_RANGE[0]} to {a.FPS_RANGE[1]} (default {a.DEFAULT_FPS})")
    p.add_argument("--belt-exaggeration", type=float, default=a.BELT_EXAGGERATION,
                   help=f"factor the belt twist is drawn with, {a.EXAGGERATION_RANGE[0]:g} to "
                        f"{a.EXAGGERATION_RANGE[1]:g} (default {a.BELT_EXAGGERATION:g})")


def _check_animation(args, out: Path, option: str) -> None:
    """Every animation setting and the output file, before any work is done."""
    from cosim import animate as a
    _writable_file(out, option, example="throw.gif")
    a.writer_for(out, option)
    a.check_int("--stride", args.stride, *a.STRIDE_RANGE)
    a.check_int("--dpi", args.dpi, *a.DPI_RANGE)
    a.check_int("--fps", args.fps, *a.FPS_RANGE)
    a.check_float("--belt-exaggeration", args.belt_exaggeration, *a.EXAGGERATION_RANGE)


def _write_animation(args, trace, geometry, out: Path, title: str, option: str) -> None:
    import warnings
    from cosim import animate as a
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", a.AnimationWarning)
        anim = a.animate(trace, geometry, out, stride=args.stride, dpi=args.dpi, fps=args.fps,
                         belt_exaggeration=args.belt_exaggeration, title=title, option=option)
    for w in caught:
        print(f"cosim {args.command}: warning: {w.message}", file=sys.stderr)
    print(f"animation: {anim.path} ({anim.frames} frames, one per {args.stride} sample"
          f"{'s' if args.stride > 1 else ''}; {anim.flight.outcome})")


def _print_series_throw(i: int, r) -> None:
    lnd = r.landing
    measured = f"{r.target_error:+13.4f}" if r.flight["status"] == "hit" else f"{r.flight['status']:>13}"
    if lnd:
        print(f"{i + 1:4d}  {r.release_time:11.4f}  {r.predicted_error:+13.4f}  {lnd['e_y_pred_sd']:11.4f}  {measured}"
              f"  {lnd['landing_residual']:+12.4f}  {lnd['landing_bias']:+16.4f}  {lnd['trust_flags']:5d}")
    else:
        print(f"{i + 1:4d}  {r.release_time:11.4f}  {r.predicted_error:+13.4f}  {'':>11}  {measured}")


def cmd_throw(args) -> int:
    from cosim import api
    from cosim.controller_fmu import checked_scenario
    from cosim.fmus import controller_fmu
    fmu = controller_fmu(args.fmi)
    scenario = checked_scenario(args.config, fmu, seed=args.seed)
    trace = Path(args.trace) if args.trace else None
    if trace is not None:
        _writable_file(trace, "--trace")
    if args.animate is not None:
        _check_animation(args, args.animate, "--animate")
    if not 1 <= args.throws <= api.MAX_SERIES:
        raise ValueError(f"--throws {args.throws}: allowed 1 to {api.MAX_SERIES}")
    if args.throws == 1:
        result = api.simulate_throw(scenario, args.controller, throw_index=args.throw_index, fmu=fmu)
    else:
        print(f"controller {args.controller}, {args.throws} throws carried (estimates, landing state); e = y_e - y_hit")
        print(" No.  release (s)  predicted (m)    +- sd (m)  measured (m)  residual (m)  landing_bias (m)  flags")
        result = api.simulate_throws(scenario, args.controller, throws=args.throws, throw_index=args.throw_index,
                                     fmu=fmu, on_throw=_print_series_throw)[-1]
        print("flags (trust_flags): 1 observer innovation high, 2 estimates not settled, 4 torque saturated, "
              "8 landing bias not converged, 16 last landing contradicted its prediction, 32 observer fallback, "
              "64 no prediction")
    f = result.flight
    actual = "not released" if f["status"] == "not released" else f"actual {result.release_time:.4f} s"
    print(f"controller {args.controller}: planned release {result.planned_release_time:.3f} s, {actual}")
    if f["status"] == "not released":
        print(f"the controller did not release the object within t_max = {scenario.experiment.t_max:g} s "
              "([experiment] t_max)")
    elif f["status"] == "hit":
        print(f"target error e = y_e - y_hit: measured {result.target_error:+.4f} m, "
              f"predicted {result.predicted_error:+.4f} m")
    else:
        print(f"the object did not reach the mark plane: {f['status']} (ended at x = {f.get('end_x')}, "
              f"y = {f.get('end_y')} m)")
    if trace is not None:
        from cosim.trace_flight import settings_beside
        from cosim.files import write_text
        result.write_csv(trace)
        write_text(settings_beside(trace), scenario.to_toml())
        print(f"trace: {trace} (units in {trace.stem}.units.json, settings in {settings_beside(trace).name})")
    if args.animate is not None:
        from cosim.trace_flight import Geometry
        _write_animation(args, result, Geometry.of(scenario), args.animate, f"{args.controller} throw", "--animate")
    return 0


def add_animate(p):
    p.add_argument("trace", type=Path, metavar="TRACE.csv",
                   help="a trace: traces/*.csv of a run folder, or written by cosim throw --trace")
    p.add_argument("--out", type=Path, default=None,
                   help="the animation: .gif (pillow) or .mp4 (needs ffmpeg) (default: TRACE with .gif)")
    p.add_argument("--config", metavar="TOML", default=None,
                   help="the settings the trace was run with (default: settings.toml or campaign.toml of "
                        "the trace's run folder)")
    _animation_options(p)


def cmd_animate(args) -> int:
    from cosim.trace_flight import Geometry, load_trace, scenario_for_trace
    out = args.out if args.out is not None else args.trace.with_suffix(".gif")
    _check_animation(args, out, "--out")
    trace = load_trace(args.trace)
    scenario = scenario_for_trace(args.trace, args.config)
    _write_animation(args, trace, Geometry.of(scenario), out, args.trace.stem, "--out")
    return 0


def _writable_file(path: Path, option: str, example: str = "throw.csv") -> None:
    """Refuse a path that cannot become a file before any work is done."""
    if path.is_dir():
        raise ValueError(f"{option} {path} is a folder; give a file name in it, e.g. {path / example}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ValueError(f"{option} {path}: the folder {parent} does not exist")
    import os
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{option} {path}: the folder {parent} is not writable")


def add_experiment(p):
    _common(p)
    p.add_argument("--seeds", metavar="LIST", default=None,
                   help="run the experiment once per seed into one folder, e.g. 1-8 or 1,3,5 (instead of --seed): "
                        "each seed's Table 1 and the tables over the seeds")
    p.add_argument("--out", help="output folder (overrides [experiment] out)")
    p.add_argument("--throws", type=int, help="throws per controller (default 10, the paper's)")
    p.add_argument("--resume", action="store_true", help="complete an interrupted run in --out")
    p.add_argument("--force", action="store_true", help="start over in a non-empty --out")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1: this process)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def cmd_experiment(args) -> int:
    import time
    from cosim import api
    t0 = time.perf_counter()
    if args.seed is not None and args.seeds is not None:
        raise ValueError("--seed and --seeds exclude each other: give one seed, or several")
    from cosim.scenario import parse_seeds
    seeds = None if args.seeds is None else parse_seeds(args.seeds, "--seeds")
    res = api.run_experiment(args.config, out=args.out, seed=args.seed, seeds=seeds, throws=args.throws,
                             fmi_version=args.fmi,
                             resume=args.resume, force=args.force, progress=not args.no_progress,
                             workers=args.workers)
    print(res.table1_markdown())
    if len(res.seeds) > 1:
        print(f"Table 1 above: seed {res.seeds[0]}. Over the {len(res.seeds)} seeds:\n")
        print(res.over_seeds_markdown())
    print(f"{len(res.rows)} throws in {time.perf_counter() - t0:.1f} s; report.html, Table 1, Fig. 9, traces and "
          f"settings in {res.folder}/")
    return 0


# --- campaign ------------------------------------------------------------------------------------
def add_campaign(p):
    p.add_argument("--config", metavar="CAMPAIGN.toml", required=True,
                   help="a scenario file with a [campaign] table (see cosim/campaign.py)")
    p.add_argument("--out", required=True, help="output folder (results.parquet, campaign.toml, summary.csv, figures)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on a Dask distributed cluster: the scheduler's address, e.g. tcp://host:8786")
    p.add_argument("--resume", action="store_true", help="complete an interrupted campaign in --out")
    p.add_argument("--force", action="store_true", help="start over in a non-empty --out")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="the controller FMU's FMI version")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def cmd_campaign(args) -> int:
    import time
    from cosim import api
    t0 = time.perf_counter()
    res = api.run_campaign(args.config, out=args.out, workers=args.workers, scheduler=args.scheduler,
                           resume=args.resume, force=args.force, progress=not args.no_progress, fmi_version=args.fmi)
    dt = time.perf_counter() - t0
    print(f"{res.n_rows} throws ({len(res.spec.points)} points x {len(res.spec.controllers)} controllers x "
          f"{res.spec.throws_per_point}) in {dt:.1f} s; report.html, results.parquet, summary.csv"
          f"{', figures' if res.figures else ''} in {res.folder}/")
    return 0


# --- plan ------------------------------------------------------------------------------------------
def add_plan(p):
    from cosim.maps import GRID_MAX, DesignConfig
    d = DesignConfig()
    p.add_argument("--x-e", type=float, default=d.x_e, help="mark x_e [m] (default %(default)s)")
    p.add_argument("--y-e", type=float, default=d.y_e, help="mark y_e [m] (default %(default)s)")
    p.add_argument("--t-t", type=float, default=d.t_t,
                   help="total time t_t = t_r + t_f [s] for Figs. 4-6 and the choice (default %(default)s)")
    p.add_argument("--t-c", type=float, default=d.t_c,
                   help="t_c = t_r - t_S1, half the release stage [s] (default %(default)s)")
    p.add_argument("--weight", type=float, default=0.5,
                   help="weight w of the target error in J = w e_norm + (1 - w) w_norm, in [0, 1] "
                        "(default %(default)s)")
    p.add_argument("--snap", type=float, metavar="TS", default=None,
                   help="move t_c so that the planned t_r is a multiple of the sample period TS [s]")
    p.add_argument("--grid", type=int, default=d.n, help=f"grid points per axis, 10 to {GRID_MAX} (default %(default)s)")
    p.add_argument("--tau-max", type=float, nargs=2, default=d.tau_max, metavar=("TAU1", "TAU2"),
                   help="torque limits [N m] for the feasible domain (default %(default)s; 'inf inf' ignores)")
    p.add_argument("--theta0", type=float, nargs=2, default=d.theta0, metavar=("TH1", "TH2"),
                   help="initial joint angles [rad] (default %(default)s)")
    p.add_argument("--fig7-t-t", type=float, nargs="+", default=[0.7, 0.8], metavar="T_T",
                   help="t_t values of the Fig. 7 panels (default %(default)s, the paper's)")
    p.add_argument("--out", default="runs/plan", help="directory for the figures (default %(default)s)")
    p.add_argument("--no-figures", action="store_true", help="only print the choice")
    p.add_argument("--write-toml", metavar="FILE", default=None,
                   help="write the choice as a scenario file (mark, start pose, release point, timing)")
    p.add_argument("--scenario", action="store_true",
                   help="print the paper scenario's planned release times (p_r = [0.265, 0.54] m)")


def _plan_config(args, t_t):
    from cosim.maps import DesignConfig
    return DesignConfig(x_e=args.x_e, y_e=args.y_e, t_t=t_t, t_c=args.t_c, n=args.grid,
                        tau_max=tuple(args.tau_max), theta0=tuple(args.theta0))


def _check_plan_args(args) -> None:
    from cosim import trajectory as P
    from cosim.scenario import check_number, SettingsError
    if not 0.0 <= args.weight <= 1.0:
        raise ValueError(f"--weight {args.weight} must lie in [0, 1] (0: max joint speed only, "
                         "1: target error only)")
    errors = [None if args.snap is None else check_number("--snap [s]", args.snap, 1e-4, 1.0)]
    errors += [check_number("--fig7-t-t [s]", t, 0.0, P.T_MAX, lo_open=True) for t in args.fig7_t_t]
    if len(args.fig7_t_t) > 6:
        errors.append(f"--fig7-t-t has {len(args.fig7_t_t)} values; at most 6 panels")
    errors = [e for e in errors if e]
    if errors:
        raise SettingsError("the options", errors)
    if args.write_toml:
        _writable_file(Path(args.write_toml), "--write-toml")
    if not args.no_figures:
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise ValueError(f"--out {out} is a file, not a folder")


def cmd_plan(args) -> int:
    from cosim.figures import write_plan_figures
    from cosim.maps import plan, scenario_report
    from cosim.scenario import paper_design
    _check_plan_args(args)
    if args.scenario:
        print(scenario_report(Ts=args.snap or paper_design()["Ts"], t_c=args.t_c, x_e=args.x_e, y_e=args.y_e))
        print()
    cfg = _plan_config(args, args.t_t)
    design = plan(cfg, weight=args.weight, snap=args.snap)
    maps, throw = design.maps, design.plan
    print(f"cosim plan: mark [{cfg.x_e:g}, {cfg.y_e:g}] m, t_t = {cfg.t_t:g} s, weight w = {args.weight:g} "
          f"(J = w e_norm + (1 - w) w_norm, each normalised by its min/max over the feasible domain)")
    print(f"  chosen release point p_r = [{design.x_r:.4f}, {design.y_r:.4f}] m (grid {cfg.n} x {cfg.n}, "
          f"J = {design.criterion:.4f})")
    snap_txt = ""
    if args.snap is not None:
        snap_txt = f" = {throw.t_r / args.snap:.6f} samples of {args.snap * 1e3:g} ms (t_c snapped)"
    print(f"  t_c = {throw.t_c:.9f} s, release time t_r = {throw.t_r:.6f} s{snap_txt}, flight t_f = {throw.t_f:.4f} s")
    print(f"  release angles [{throw.theta_r[0]:.4f}, {throw.theta_r[1]:.4f}] rad, rates "
          f"[{throw.omega_r[0]:.3f}, {throw.omega_r[1]:.3f}] rad/s, {throw.n_solutions} valid root(s)")
    e_pos, e_vel = design.sensitivity
    print(f"  target-error sensitivity: position +-{cfg.shift:g} m -> {e_pos:.3f} m, "
          f"velocity +-{cfg.vel_scale * 100:g} % -> {e_vel:.3f} m")
    print(f"  planned peak torque (nominal model, Ts/2 grid) [{throw.tau_max[0]:.2f}, {throw.tau_max[1]:.2f}] N m "
          f"(limits {cfg.tau_max[0]:g}, {cfg.tau_max[1]:g})")
    if throw.tau_max[0] > cfg.tau_max[0] or throw.tau_max[1] > cfg.tau_max[1]:
        print("  warning: the planned torque exceeds tau_max (the FMU would refuse this plan); "
              "change --snap/--t-c or --weight")
    if not args.no_figures:
        write_plan_figures(maps, args.out, args.fig7_t_t, lambda t_t: _plan_config(args, t_t))
        print(f"  figures written to {args.out}/")
    if args.write_toml:
        design.write_toml(args.write_toml)
        print(f"  throw settings written to {args.write_toml}")
    return 0


# subcommand -> (add its arguments, run it, one-line help)
# --- calibrate-belt ------------------------------------------------------------------------------
def add_calibrate_belt(p):
    from cosim.calibrate import DEFAULT_RANGE, MAX_POINTS, MAX_SCALES, MAX_THROWS, MODEL_SCALES
    _common(p)
    p.add_argument("--throws", type=int, default=2,
                   help=f"nominal throws whose encoder readings are fitted, 1 to {MAX_THROWS} (default 2)")
    p.add_argument("--points", type=int, default=15,
                   help=f"candidates on the geometric grid before the refinement, 5 to {MAX_POINTS} (default 15)")
    p.add_argument("--range", type=float, nargs=2, default=DEFAULT_RANGE, metavar=("LOW", "HIGH"),
                   help=f"stiffness range to scan [N m/rad] (default {DEFAULT_RANGE[0]:g} {DEFAULT_RANGE[1]:g})")
    p.add_argument("--model-scales", type=float, nargs="+", default=MODEL_SCALES, metavar="S",
                   help="the observer's rigid model fitted as the nominal one times each of these, up "
                        f"to {MAX_SCALES} in [0.1, 10] (default {' '.join(f'{v:g}' for v in MODEL_SCALES)}; "
                        "1 = the nominal model as given)")
    p.add_argument("--write-toml", type=Path, metavar="FILE",
                   help="write the complete settings with [controller] belt_stiffness = the result")


def cmd_calibrate_belt(args) -> int:
    from cosim.controller_fmu import checked_scenario
    from cosim.fmus import controller_fmu
    from cosim.calibrate import calibrate_belt, write_calibrated
    if args.write_toml is not None:
        _writable_file(args.write_toml, "--write-toml")
    fmu = controller_fmu(args.fmi)
    scenario = checked_scenario(args.config, fmu, seed=args.seed)
    cal = calibrate_belt(scenario, throws=args.throws, points=args.points,
                         stiffness_range=tuple(args.range), model_scales=tuple(args.model_scales), fmu=fmu)
    print(cal.report())
    if args.write_toml is not None:
        print(f"settings: {write_calibrated(scenario, cal, args.write_toml, fmu=fmu)}")
    return 0


SUBCOMMANDS = {
    "build": (add_build, cmd_build, "build fmus/ThrowController.fmu (FMI 2), ThrowController3.fmu (FMI 3), "
              "the plant ThrowingArm.fmu and the system ThrowingRobot.ssp"),
    "throw": (add_throw, cmd_throw, "co-simulate one throw and print its target error"),
    "experiment": (add_experiment, cmd_experiment,
                   "run the paper experiment: nominal, the paper's and our proposed controller; Table 1, Fig. 9"),
    "campaign": (add_campaign, cmd_campaign,
                 "many throws over a grid or Monte-Carlo samples of settings, on all cores or a Dask cluster"),
    "animate": (add_animate, cmd_animate,
                "an animation (GIF, or MP4 with ffmpeg) of a recorded throw: the arm, the belt, the flight"),
    "plan": (add_plan, cmd_plan, "trajectory design maps (Figs. 4-7) and the release point for a mark"),
    "calibrate-belt": (add_calibrate_belt, cmd_calibrate_belt,
                       "find the belt stiffness for the controller's belt observer from nominal throws"),
}


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (add, run, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        add(p)
        p.set_defaults(_run=run)
    return parser


def main(argv: list[str] | None = None) -> int:
    from cosim.executor import RunInterrupted
    args = make_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except RunInterrupted as exc:
        where = getattr(args, "out", None) or "the output folder"
        if exc.complete:
            print(f"cosim {args.command}: {exc} after the last throw; the reports are written and the run in "
                  f"{where} is complete", file=sys.stderr)
        else:
            print(f"cosim {args.command}: {exc}; every finished throw is kept in {where}; "
                  f"complete the run with --resume", file=sys.stderr)
        return EXIT_SIGTERM if exc.signum == 15 else EXIT_SIGINT
    except KeyboardInterrupt:
        print(f"cosim {args.command}: interrupted", file=sys.stderr)
        return EXIT_SIGINT
    except (ValueError, FileNotFoundError, RuntimeError, OSError) as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR


if __name__ == "__main__":
    sys.exit(main())
