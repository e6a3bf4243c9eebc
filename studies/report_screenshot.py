"""The documented browser check of report.html (run on purpose, not collected by pytest): the paper
experiment into a temporary folder (or a run folder given), its report.html rendered by headless
Chromium into docs/report.png, the README's screenshot; with --throw-gif also the README's
animation of a proposed throw.

    python studies/report_screenshot.py [RUN] [--out docs/report.png] [--width 1200] [--height 1500]
                                      [--throw-gif docs/throw.gif]

Chromium: `apt-get install chromium` (Debian), or any of chromium-browser, google-chrome on PATH;
as root it runs with --no-sandbox. tests/cosim/test_report.py renders the report the same way (tests/helpers/browser.py)
whenever a browser is found.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tests" / "helpers"))

from browser import screenshot  # noqa: E402
from cosim.trace_flight import Geometry, load_trace, scenario_for_trace


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", nargs="?", type=Path, help="a run folder with report.html (default: run the paper "
                                                       "experiment into a temporary folder)")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "report.png")
    ap.add_argument("--width", type=int, default=1200)
    ap.add_argument("--height", type=int, default=1500)
    ap.add_argument("--throw-gif", type=Path, default=None,
                    help="also write the animation of the run's proposed throw 1 here (stride 2, 80 dpi)")
    args = ap.parse_args(argv)
    if not (200 <= args.width <= 4000 and 200 <= args.height <= 20000):
        ap.error(f"--width {args.width} / --height {args.height}: allowed 200-4000 / 200-20000 pixels")
    tmp = None
    run = args.run
    if run is None:
        import cosim
        tmp = Path(tempfile.mkdtemp(prefix="report-shot-"))
        run = cosim.run_experiment(out=tmp / "paper", progress=False).folder
    try:
        page = run / "report.html"
        if not page.is_file():
            raise SystemExit(f"{page} not found: give a run folder of cosim experiment or cosim campaign")
        done = screenshot(page, args.out, args.width, args.height)
        if done.returncode != 0 or not args.out.is_file():
            raise SystemExit(f"the browser failed ({done.returncode}):\n{done.stderr[-2000:]}")
        from PIL import Image
        with Image.open(args.out) as im:
            print(f"{args.out}: {im.size[0]} x {im.size[1]} pixels, {args.out.stat().st_size / 1e3:.0f} kB")
        if args.throw_gif is not None:
            from cosim import animate
            trace = run / "traces" / "proposed_01.csv"
            anim = animate.animate(load_trace(trace), Geometry.of(scenario_for_trace(trace)),
                                   args.throw_gif, stride=2, dpi=80, title="proposed throw 1 of the paper experiment")
            print(f"{anim.path}: {anim.frames} frames, {anim.path.stat().st_size / 1e6:.2f} MB")
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
