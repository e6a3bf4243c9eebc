"""Build the controller FMU (fmus/ThrowController.fmu) from controller_fmu_src/, on demand.

`build_fmu()` rebuilds when the FMU is missing or older than any of its sources; the work is done
by controller_fmu_src/build_fmu.py (standard library + a C compiler), which this module loads.
"""
from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SRC_DIR = REPO / "controller_fmu_src"


def _builder():
    spec = importlib.util.spec_from_file_location("throw_controller_build_fmu", SRC_DIR / "build_fmu.py")
    if spec is None or spec.loader is None:
        raise FileNotFoundError(f"controller sources not found: {SRC_DIR / 'build_fmu.py'}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fmu_path() -> Path:
    """Where the controller FMU is (or will be) built."""
    return REPO / "fmus" / "ThrowController.fmu"


def _sources() -> list[Path]:
    return sorted(p for p in SRC_DIR.iterdir() if p.suffix in (".c", ".h", ".xml", ".py"))


def is_stale(path: Path | None = None) -> bool:
    """True when the FMU is missing or older than any source file."""
    path = Path(path or fmu_path())
    if not path.is_file():
        return True
    built = path.stat().st_mtime
    return any(src.stat().st_mtime > built for src in _sources())


def build_fmu(force: bool = False, out: Path | None = None, cc: str | None = None, verbose: bool = False) -> Path:
    """Path of an up-to-date controller FMU, compiling it first if needed (RuntimeError on failure)."""
    path = Path(out or fmu_path())
    if force or is_stale(path):
        _builder().build(path, cc=cc, verbose=verbose)
    return path


def configure_build(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--force", action="store_true", help="rebuild even when the FMU is up to date")
    parser.add_argument("--out", type=Path, default=None, help=f"FMU file to write (default: {fmu_path().relative_to(REPO)})")
    parser.add_argument("--cc", default=None, help="C compiler command (default: $CC or cc)")
    parser.add_argument("-v", "--verbose", action="store_true", help="print the compiler command")


def run_build(args: argparse.Namespace) -> int:
    path = build_fmu(force=args.force, out=args.out, cc=args.cc, verbose=args.verbose)
    print(path)
    return 0
