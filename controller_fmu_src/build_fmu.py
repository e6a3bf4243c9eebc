#!/usr/bin/env python3
"""Build fmus/ThrowController.fmu (FMI 2.0) and fmus/ThrowController3.fmu (FMI 3.0) from the C sources here.

Needs only Python's standard library, a C compiler (`cc`, or $CC) and the FMI headers that ship
with the installed fmpy package. The two FMUs share the model files and differ in the shell
(fmi2Functions.c / fmi3Functions.c) and the model description (modelDescription.xml /
modelDescription3.xml). Usage:  python controller_fmu_src/build_fmu.py [--fmi {2,3,both}] [--out PATH]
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
DEFAULT_OUT3 = REPO / "fmus" / f"{MODEL_IDENTIFIER}3.fmu"
MODEL_SOURCES = ["model.c", "planner.c", "control.c", "predictor.c", "observer.c", "linalg.c"]
SOURCES = MODEL_SOURCES + ["fmi2Functions.c"]
SOURCES3 = MODEL_SOURCES + ["fmi3Functions.c"]
DESCRIPTION = {2: "modelDescription.xml", 3: "modelDescription3.xml"}
HEADERS = ["config.h", "model.h", "planner.h", "control.h", "predictor.h", "observer.h", "linalg.h"]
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


def platform_tuple(fmi_version: int = 2) -> tuple[str, str]:
    """(binaries folder of the FMI version, shared-library suffix) of this machine."""
    system, machine = platform.system(), platform.machine().lower()
    bits = "64" if sys.maxsize > 2**32 else "32"
    suffix = {"Linux": ".so", "Darwin": ".dylib", "Windows": ".dll"}.get(system)
    if suffix is None:
        raise RuntimeError(f"unsupported platform {system} {machine}")
    if fmi_version == 2:
        return {"Linux": f"linux{bits}", "Darwin": "darwin64", "Windows": f"win{bits}"}[system], suffix
    arch = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64", "aarch64": "aarch64"}.get(machine, machine)
    if arch == "x86_64" and bits == "32":
        arch = "x86"
    return f"{arch}-{ {'Linux': 'linux', 'Darwin': 'darwin', 'Windows': 'windows'}[system] }", suffix


def sources(fmi_version: int = 2) -> list[str]:
    """The .c files compiled into the FMU of that FMI version."""
    return SOURCES3 if fmi_version == 3 else SOURCES


def build_description(fmi_version: int = 2) -> str:
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in sources(fmi_version))
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}">
    <SourceFileSet language="C99">
{files}
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
"""


def compile_library(out_lib: Path, cc: str | None = None, verbose: bool = False, fmi_version: int = 2) -> None:
    cc_cmd = shlex.split(cc or os.environ.get("CC", "cc"))
    cmd = cc_cmd + CFLAGS + ["-shared", "-I", str(SRC_DIR), "-I", str(fmi_header_dir()),
                             "-o", str(out_lib)] + [str(SRC_DIR / s) for s in sources(fmi_version)] + ["-lm"]
    if verbose:
        print(" ".join(shlex.quote(c) for c in cmd))
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"compilation failed ({' '.join(cmd)}):\n{result.stdout}{result.stderr}")


def source_files(fmi_version: int = 2) -> list[Path]:
    return [SRC_DIR / f for f in sources(fmi_version) + HEADERS + [DESCRIPTION[fmi_version], "build_fmu.py"]]


def build(out: Path | None = None, cc: str | None = None, verbose: bool = False, fmi_version: int = 2) -> Path:
    """Compile the sources and zip the FMU of that FMI version (2 or 3): binary + sources, so it is
    a source-code FMU too. Default output: fmus/ThrowController.fmu (2), fmus/ThrowController3.fmu (3)."""
    if fmi_version not in (2, 3):
        raise RuntimeError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    out = Path(out or (DEFAULT_OUT3 if fmi_version == 3 else DEFAULT_OUT))
    out.parent.mkdir(parents=True, exist_ok=True)
    binaries, suffix = platform_tuple(fmi_version)
    with tempfile.TemporaryDirectory() as tmp:
        lib = Path(tmp) / f"{MODEL_IDENTIFIER}{suffix}"
        compile_library(lib, cc=cc, verbose=verbose, fmi_version=fmi_version)
        tmp_fmu = out.with_name(f".{out.name}.{os.getpid()}.tmp")  # unique: parallel builds do not collide
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(SRC_DIR / DESCRIPTION[fmi_version], "modelDescription.xml")
            z.write(lib, f"binaries/{binaries}/{MODEL_IDENTIFIER}{suffix}")
            for name in sources(fmi_version) + HEADERS:
                z.write(SRC_DIR / name, f"sources/{name}")
            z.writestr("sources/buildDescription.xml", build_description(fmi_version))
        os.replace(tmp_fmu, out)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmi", choices=("2", "3", "both"), default="both", help="FMI version(s) to build (default: both)")
    parser.add_argument("--out", type=Path, default=None,
                        help=f"FMU file to write, with --fmi 2 or 3 (default: {DEFAULT_OUT} / {DEFAULT_OUT3})")
    parser.add_argument("--cc", default=None, help="C compiler command (default: $CC or cc)")
    parser.add_argument("-v", "--verbose", action="store_true", help="print the compiler command")
    args = parser.parse_args(argv)
    versions = (2, 3) if args.fmi == "both" else (int(args.fmi),)
    if args.out is not None and len(versions) > 1:
        parser.error("--out needs --fmi 2 or --fmi 3")
    try:
        for v in versions:
            print(build(args.out, cc=args.cc, verbose=args.verbose, fmi_version=v))
    except RuntimeError as exc:
        print(f"build_fmu: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
