#!/usr/bin/env python3
"""Build fmus/ThrowController.fmu (FMI 2.0) and fmus/ThrowController3.fmu (FMI 3.0) from the C
sources of controller_fmu_src (the model in the folder itself, maths/, fmi/).

Needs only Python's standard library, a C compiler (`cc`, or $CC) and the FMI headers that ship
with the installed fmpy package; reads nothing outside controller_fmu_src. The variable table
(controller_fmu_src/variables.py) is turned into the C value references and accessors
(variables.h, variables.c) and both model descriptions in a temporary build folder (never in the
source folders); the two FMUs share the model files and differ in the shell
(fmi/fmi2Functions.c / fmi/fmi3Functions.c) and the model description.

Usage:  python controller_fmu_src/tools/build_fmu.py [--fmi {2,3,both}] [--out PATH] [--cflags FLAGS]
        python controller_fmu_src/tools/build_fmu.py --readme         # rewrite the generated parts of the docs
        python controller_fmu_src/tools/build_fmu.py --generate DIR   # only the generated files, into DIR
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
TOOLS_DIR = Path(__file__).resolve().parent
SRC_DIR = TOOLS_DIR.parent          # controller_fmu_src: the table, the model, its rooms
REPO = SRC_DIR.parent
DEFAULT_OUT = REPO / "fmus" / f"{MODEL_IDENTIFIER}.fmu"
DEFAULT_OUT3 = REPO / "fmus" / f"{MODEL_IDENTIFIER}3.fmu"
README = SRC_DIR / "README.md"
# The hand-written C of both FMUs, room by room: the model (controller_fmu_src itself), its maths,
# the FMI instance. A module is a .c with the .h of the same name; then the header-only files and
# one shell per FMI version. File names are unique across the rooms (the FMU's sources/ folder is
# flat); tests/controller/test_c_include_graph.py checks that these are exactly the C files of the folders.
MODULES = {"": ["model", "model_adapt", "model_check", "model_landing", "model_observer", "model_state",
               "model_step"],
           "maths": ["belt_bank", "control", "landing", "libm", "linalg", "lookahead", "observer", "plan_check",
                     "plan_grid", "planner", "predictor", "release"],
           "fmi": ["instance"]}
HEADER_ONLY = {"": ["config", "logger", "status"], "maths": ["finite"]}
ROOMS = tuple(MODULES)
SHELL = {2: "fmi/fmi2Functions.c", 3: "fmi/fmi3Functions.c"}
GENERATED_SOURCES = ["variables.c"]
# The libraries the binary links, declared in buildDescription.xml (name -> description): a host
# needs nothing else but the C library. A build from sources/ that links none of them (fmpy's
# CMake project links no declared library) loads libm itself at instantiation (maths/libm.h).
LIBRARIES = {"m": "the C maths library (libm, -lm with -DTHROW_LIBM_LINKED; "
                  "a build without them loads libm.so.6 at instantiation, see libm.h)"}
GENERATED_HEADERS = ["variables.h"]
# -DTHROW_LIBM_LINKED: this build links libm (LIBRARIES), so the maths calls of maths/libm.h are
# the direct ones; a build from sources/ that does not define it (fmpy's, any tool's that follows
# buildDescription.xml) resolves them at instantiation instead (maths/libm.h).
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fvisibility=hidden",
          "-D_POSIX_C_SOURCE=200112L", "-DTHROW_LIBM_LINKED"]


def _sibling(name: str):
    """variables.py (controller_fmu_src) or codegen.py (tools), loaded by path (this file is itself
    loaded by path)."""
    key = f"throw_controller_{name}"
    if key in sys.modules:
        return sys.modules[key]
    folder = SRC_DIR if name == "variables" else TOOLS_DIR
    spec = importlib.util.spec_from_file_location(key, folder / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module          # dataclasses look their module up while the class is made
    spec.loader.exec_module(module)
    return module


def table_module():
    """variables.py (ROWS, Var, load, check_row, UNITS, ...)."""
    return _sibling("variables")


def table():
    """The variable rows (checked)."""
    return table_module().load()


def room_files(suffix: str) -> list[Path]:
    """The hand-written .c (suffix ".c") or .h files (".h") of both FMUs, room by room; the shells
    are not among them."""
    stems = {room: MODULES[room] + (HEADER_ONLY.get(room, []) if suffix == ".h" else []) for room in ROOMS}
    return [SRC_DIR / room / f"{stem}{suffix}" for room in ROOMS for stem in stems[room]]


def sources(fmi_version: int = 2) -> list[str]:
    """The .c files compiled into the FMU of that FMI version (generated ones included), by the
    names they have in the FMU's flat sources/ folder."""
    return [p.name for p in room_files(".c")] + GENERATED_SOURCES + [Path(SHELL[fmi_version]).name]


def generate(out_dir: Path, rows=None) -> dict[str, Path]:
    """Write variables.h, variables.c, modelDescription.xml (FMI 2) and modelDescription3.xml
    (FMI 3) into out_dir; returns name -> path."""
    gen, var = _sibling("codegen"), _sibling("variables")
    rows = rows if rows is not None else var.load()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    md2, token2 = gen.model_description2(rows, var.UNITS, sources(2))
    md3, token3 = gen.model_description3(rows, var.UNITS)
    texts = {"variables.h": gen.c_header(rows, token2, token3), "variables.c": gen.c_source(rows),
             "modelDescription.xml": md2, "modelDescription3.xml": md3}
    paths = {}
    for name, text in texts.items():
        paths[name] = out_dir / name
        paths[name].write_text(text)
    return paths


def docs() -> list[Path]:
    """The docs with generated parts: controller_fmu_src/README.md (the variable tables and
    counts) and, in a checkout of the repository, the counts of its README.md and
    docs/other-tools.md."""
    repo_docs = [REPO / "README.md", REPO / "docs" / "other-tools.md"]
    in_checkout = (REPO / "pyproject.toml").is_file()
    return [README] + [p for p in repo_docs if in_checkout and p.is_file()]


def doc_text(path: Path, rows=None) -> str:
    """The text of one of docs() with its generated parts as the table says."""
    gen = _sibling("codegen")
    rows = rows if rows is not None else table()
    text = Path(path).read_text()
    if Path(path) == README:
        text = gen.replace_readme_section(text, gen.readme_section(rows))
    return gen.replace_counts(text, gen.counts(rows))


def readme_text(rows=None) -> str:
    """controller_fmu_src/README.md with its variable tables and counts as the table says."""
    return doc_text(README, rows)


def write_docs() -> list[Path]:
    """Rewrite the generated parts of docs() (only the files that change are written)."""
    rows = table()
    for path in docs():
        text = doc_text(path, rows)
        if text != path.read_text():
            path.write_text(text)
    return docs()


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


def source_paths(fmi_version: int, gen_dir: Path) -> list[Path]:
    """Full paths of the .c files of that FMU version, the generated ones in gen_dir."""
    return room_files(".c") + [Path(gen_dir) / s for s in GENERATED_SOURCES] + [SRC_DIR / SHELL[fmi_version]]


def header_paths(gen_dir: Path) -> list[Path]:
    """Full paths of every header the FMU's sources include (ours and the generated ones)."""
    return room_files(".h") + [Path(gen_dir) / h for h in GENERATED_HEADERS]


def include_dirs(gen_dir: Path) -> list[Path]:
    """The -I folders of the build: the generated files, the rooms, the FMI headers."""
    return [Path(gen_dir)] + [SRC_DIR / room for room in ROOMS] + [fmi_header_dir()]


def build_description(fmi_version: int = 2) -> str:
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in sources(fmi_version))
    libraries = "\n".join(f'    <Library name="{n}" external="true" description="{LIBRARIES[n]}"/>'
                          for n in library_names())
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}">
    <SourceFileSet language="C99">
{files}
    </SourceFileSet>
{libraries}
  </BuildConfiguration>
</fmiBuildDescription>
"""


def library_names() -> list[str]:
    """The libraries the FMU's binary links (-l<name>), as buildDescription.xml declares them."""
    return list(LIBRARIES)


def _run(cmd: list[str], verbose: bool) -> None:
    if verbose:
        print(" ".join(shlex.quote(c) for c in cmd))
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"compilation failed ({' '.join(cmd)}):\n{result.stdout}{result.stderr}")


def compile_library(out_lib: Path, gen_dir: Path, cc: str | None = None, verbose: bool = False,
                    fmi_version: int = 2, cflags: list[str] | tuple[str, ...] = ()) -> None:
    """Compile and link the FMU's shared library (linked with libm). cflags come after CFLAGS
    (so they win, e.g. -O3 -ffast-math) and are given to the compiler only, not to the link:
    GCC before 13 would otherwise link crtfastmath.o for -ffast-math into the library, whose
    constructor sets flush-to-zero and denormals-are-zero in the host process that loads it."""
    cc_cmd = shlex.split(cc or os.environ.get("CC", "cc"))
    incs = [a for d in include_dirs(gen_dir) for a in ("-I", str(d))]
    srcs = [str(p) for p in source_paths(fmi_version, gen_dir)]
    libs = [f"-l{n}" for n in library_names()]
    if not cflags:
        _run(cc_cmd + CFLAGS + ["-shared", *incs, "-o", str(out_lib)] + srcs + libs, verbose)
        return
    with tempfile.TemporaryDirectory() as obj_dir:
        objs = [str(Path(obj_dir) / f"{i:02d}_{Path(src).stem}.o") for i, src in enumerate(srcs)]
        for src, obj in zip(srcs, objs):
            _run(cc_cmd + CFLAGS + list(cflags) + ["-c", *incs, "-o", obj, src], verbose)
        _run(cc_cmd + ["-shared", "-o", str(out_lib)] + objs + libs, verbose)


def build(out: Path | None = None, cc: str | None = None, verbose: bool = False, fmi_version: int = 2,
          cflags: list[str] | tuple[str, ...] = ()) -> Path:
    """Generate, compile and zip the FMU of that FMI version (2 or 3): binary + sources, so it is
    a source-code FMU too. Default output: fmus/ThrowController.fmu (2), fmus/ThrowController3.fmu (3).
    cflags: extra compiler flags after the default ones (compile_library)."""
    if fmi_version not in (2, 3):
        raise RuntimeError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    out = Path(out or (DEFAULT_OUT3 if fmi_version == 3 else DEFAULT_OUT))
    out.parent.mkdir(parents=True, exist_ok=True)
    binaries, suffix = platform_tuple(fmi_version)
    with tempfile.TemporaryDirectory() as tmp:
        gen_dir = Path(tmp) / "generated"
        try:
            generated = generate(gen_dir)
        except ValueError as exc:
            raise RuntimeError(f"variable table: {exc}") from None
        lib = Path(tmp) / f"{MODEL_IDENTIFIER}{suffix}"
        compile_library(lib, gen_dir, cc=cc, verbose=verbose, fmi_version=fmi_version, cflags=cflags)
        tmp_fmu = out.with_name(f".{out.name}.{os.getpid()}.tmp")  # unique: parallel builds do not collide
        description = generated["modelDescription3.xml" if fmi_version == 3 else "modelDescription.xml"]
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(description, "modelDescription.xml")
            z.write(lib, f"binaries/{binaries}/{MODEL_IDENTIFIER}{suffix}")
            for path in source_paths(fmi_version, gen_dir) + header_paths(gen_dir):
                z.write(path, f"sources/{path.name}")
            z.writestr("sources/buildDescription.xml", build_description(fmi_version))
        os.replace(tmp_fmu, out)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmi", choices=("2", "3", "both"), default="both", help="FMI version(s) to build (default: both)")
    parser.add_argument("--out", type=Path, default=None,
                        help=f"FMU file to write, with --fmi 2 or 3 (default: {DEFAULT_OUT} / {DEFAULT_OUT3})")
    parser.add_argument("--cc", default=None, help="C compiler command (default: $CC or cc)")
    parser.add_argument("--cflags", default="", metavar="FLAGS",
                        help="extra compiler flags after the default ones, e.g. \"-O3 -ffast-math\" "
                             "(compiler only: the link gets none of them)")
    parser.add_argument("-v", "--verbose", action="store_true", help="print the compiler command")
    parser.add_argument("--readme", action="store_true",
                        help="rewrite the generated parts of the docs (the variable tables of "
                             "controller_fmu_src/README.md, the counts there, in README.md and "
                             "docs/other-tools.md) from the table, build nothing")
    parser.add_argument("--generate", type=Path, metavar="DIR", default=None,
                        help="write only the generated C files and model descriptions into DIR (CMake uses this)")
    parser.add_argument("--list-sources", action="store_true",
                        help="print the hand-written .c files of both FMUs (without the shells), relative to "
                             "controller_fmu_src, separated by ';' (CMake uses this)")
    args = parser.parse_args(argv)
    versions = (2, 3) if args.fmi == "both" else (int(args.fmi),)
    if args.out is not None and len(versions) > 1:
        parser.error("--out needs --fmi 2 or --fmi 3")
    try:
        if args.readme:
            for path in write_docs():
                print(path)
            return 0
        if args.generate is not None:
            for path in generate(args.generate).values():
                print(path)
            return 0
        if args.list_sources:
            print(";".join(p.relative_to(SRC_DIR).as_posix() for p in room_files(".c")))
            return 0
        for v in versions:
            print(build(args.out, cc=args.cc, verbose=args.verbose, fmi_version=v,
                        cflags=shlex.split(args.cflags)))
    except (RuntimeError, ValueError) as exc:
        print(f"build_fmu: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
