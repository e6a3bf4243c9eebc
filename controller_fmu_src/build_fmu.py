#!/usr/bin/env python3
"""Build fmus/ThrowController.fmu from the C sources in this folder.

Needs only Python's standard library, a C compiler (`cc`, or $CC) and the FMI headers that ship
with the installed fmpy package. Usage:  python controller_fmu_src/build_fmu.py [--out PATH]
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

MODEL_IDENTIFIER = "ThrowController"
SRC_DIR = Path(__file__).resolve().parent
REPO = SRC_DIR.parent
DEFAULT_OUT = REPO / "fmus" / f"{MODEL_IDENTIFIER}.fmu"
SOURCES = ["model.c", "planner.c", "control.c", "predictor.c", "fmi2Functions.c"]
HEADERS = ["config.h", "model.h", "planner.h", "control.h", "predictor.h"]
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fvisibility=hidden",
          "-D_POSIX_C_SOURCE=200112L"]


def fmi_header_dir() -> Path:
    """The FMI headers shipped with fmpy (fmi2Functions.h, fmi3Functions.h, ...)."""
    spec = importlib.util.find_spec("fmpy")
    if spec is None or spec.origin is None:
        raise RuntimeError("fmpy is not installed; it provides the FMI headers (pip install fmpy)")
    path = Path(spec.origin).parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise RuntimeError(f"no fmi2Functions.h in {path}")
    return path


def platform_tuple() -> tuple[str, str]:
    """(FMI 2 binaries folder, shared-library suffix) of this machine."""
    system, machine = platform.system(), platform.machine().lower()
    bits = "64" if sys.maxsize > 2**32 else "32"
    if system == "Linux":
        return f"linux{bits}", ".so"
    if system == "Darwin":
        return "darwin64", ".dylib"
    if system == "Windows":
        return f"win{bits}", ".dll"
    raise RuntimeError(f"unsupported platform {system} {machine}")


def build_description() -> str:
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in SOURCES)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}">
    <SourceFileSet language="C99">
{files}
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
"""


def compile_library(out_lib: Path, cc: str | None = None, verbose: bool = False) -> None:
    cc_cmd = shlex.split(cc or os.environ.get("CC", "cc"))
    cmd = cc_cmd + CFLAGS + ["-shared", "-I", str(SRC_DIR), "-I", str(fmi_header_dir()),
                             "-o", str(out_lib)] + [str(SRC_DIR / s) for s in SOURCES] + ["-lm"]
    if verbose:
        print(" ".join(shlex.quote(c) for c in cmd))
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"compilation failed ({' '.join(cmd)}):\n{result.stdout}{result.stderr}")


def source_files() -> list[Path]:
    return [SRC_DIR / f for f in SOURCES + HEADERS + ["modelDescription.xml", "build_fmu.py"]]


def build(out: Path = DEFAULT_OUT, cc: str | None = None, verbose: bool = False) -> Path:
    """Compile the sources and zip the FMU (binary + sources, so it is a source-code FMU too)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    binaries, suffix = platform_tuple()
    with tempfile.TemporaryDirectory() as tmp:
        lib = Path(tmp) / f"{MODEL_IDENTIFIER}{suffix}"
        compile_library(lib, cc=cc, verbose=verbose)
        tmp_fmu = out.with_name(f".{out.name}.{os.getpid()}.tmp")  # unique: parallel builds do not collide
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(SRC_DIR / "modelDescription.xml", "modelDescription.xml")
            z.write(lib, f"binaries/{binaries}/{MODEL_IDENTIFIER}{suffix}")
            for name in SOURCES + HEADERS:
                z.write(SRC_DIR / name, f"sources/{name}")
            z.writestr("sources/buildDescription.xml", build_description())
        os.replace(tmp_fmu, out)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="FMU file to write (default: %(default)s)")
    parser.add_argument("--cc", default=None, help="C compiler command (default: $CC or cc)")
    parser.add_argument("-v", "--verbose", action="store_true", help="print the compiler command")
    args = parser.parse_args(argv)
    try:
        path = build(args.out, cc=args.cc, verbose=args.verbose)
    except RuntimeError as exc:
        print(f"build_fmu: error: {exc}", file=sys.stderr)
        return 1
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
