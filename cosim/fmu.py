"""Build the controller FMU from controller_fmu_src/, on demand: fmus/ThrowController.fmu (FMI 2.0)
or fmus/ThrowController3.fmu (FMI 3.0, `fmi_version=3`).

`build_fmu()` rebuilds when the FMU is missing or older than any of its sources (the C files, the
variable table controller_fmu_src/variables.py and cosim/data/paper.toml, which gives the
defaults); the work is done by controller_fmu_src/build_fmu.py (standard library + a C compiler),
which this module loads.
"""
from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SRC_DIR = REPO / "controller_fmu_src"


def builder():
    """controller_fmu_src/build_fmu.py as a module: `generate(dir)`, `sources(v)`, `source_paths(v,
    dir)`, `include_dirs(dir)`, `table()`, `build(...)` (for tests and tools that compile the C
    sources themselves)."""
    return _builder()


def _builder():
    spec = importlib.util.spec_from_file_location("throw_controller_build_fmu", SRC_DIR / "build_fmu.py")
    if spec is None or spec.loader is None:
        raise FileNotFoundError(f"controller sources not found: {SRC_DIR / 'build_fmu.py'}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FMI_VERSIONS = (2, 3)


def _check_version(fmi_version) -> int:
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    return int(fmi_version)


def fmu_path(fmi_version: int = 2) -> Path:
    """Where the controller FMU of that FMI version (2 or 3) is (or will be) built."""
    return REPO / "fmus" / ("ThrowController3.fmu" if _check_version(fmi_version) == 3 else "ThrowController.fmu")


def _sources() -> list[Path]:
    own = [p for p in SRC_DIR.iterdir() if p.suffix in (".c", ".h", ".py", ".txt")]
    return sorted(own + [REPO / "cosim" / "data" / "paper.toml"])


def is_stale(path: Path | None = None, fmi_version: int = 2) -> bool:
    """True when the FMU is missing or older than any source file, the variable table or the
    paper scenario's TOML (the FMU's start values)."""
    path = Path(path or fmu_path(fmi_version))
    if not path.is_file():
        return True
    built = path.stat().st_mtime
    return any(src.stat().st_mtime > built for src in _sources())


def build_fmu(force: bool = False, out: Path | None = None, cc: str | None = None, verbose: bool = False,
              fmi_version: int = 2) -> Path:
    """Path of an up-to-date controller FMU of that FMI version (2 or 3), compiling it first if
    needed (RuntimeError on failure)."""
    fmi_version = _check_version(fmi_version)
    path = Path(out or fmu_path(fmi_version))
    if force or is_stale(path, fmi_version):
        _builder().build(path, cc=cc, verbose=verbose, fmi_version=fmi_version)
    return path


def configure_build(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--force", action="store_true", help="rebuild even when the FMU is up to date")
    parser.add_argument("--fmi", choices=("2", "3", "both"), default="both", help="FMI version(s) to build (default: both)")
    parser.add_argument("--out", type=Path, default=None,
                        help=f"FMU file to write, with --fmi 2 or 3 (default: {fmu_path(2).relative_to(REPO)}, "
                             f"{fmu_path(3).relative_to(REPO)})")
    parser.add_argument("--cc", default=None, help="C compiler command (default: $CC or cc)")
    parser.add_argument("-v", "--verbose", action="store_true", help="print the compiler command")


def run_build(args: argparse.Namespace) -> int:
    versions = FMI_VERSIONS if getattr(args, "fmi", "both") == "both" else (int(args.fmi),)
    if args.out is not None and len(versions) > 1:
        raise ValueError("--out needs --fmi 2 or --fmi 3")
    for v in versions:
        print(build_fmu(force=args.force, out=args.out, cc=args.cc, verbose=args.verbose, fmi_version=v))
    return 0
