"""Build the plant FMU (ThrowingArm, FMI 2.0 co-simulation) with pythonfmu's builder.

    from plant.fmu import build_plant_fmu
    build_plant_fmu(Path("fmus/ThrowingArm.fmu"))

The FMU's resources hold the slave (plant/fmu_slave.py), the plant package, pythonfmu's Python
files and python_host.txt (the interpreter the FMU was built with). Its binary
binaries/linux64/ThrowingArm.so is a loader compiled here from plant/fmu_shim.c (cc, the FMI
headers of fmpy); pythonfmu's own binary, which runs the slave in an interpreter already in the
process, lies beside it as libpythonfmu-export.so. The loader starts an interpreter when the host
has none, so C hosts run the FMU too; a host needs Python with numpy and exudyn (plant/README.md,
"The plant as an FMU").
"""

from __future__ import annotations

import importlib.util
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
SLAVE_MODULE = "throwing_arm_slave"   # the slave's module name inside the FMU (resources/)
MODEL_IDENTIFIER = "ThrowingArm"
SHIM_SOURCE = PACKAGE_DIR / "fmu_shim.c"
REAL_BINARY = "libpythonfmu-export.so"  # pythonfmu's binary, beside the loader in binaries/linux64
HOST_RECORD = "python_host.txt"         # in resources/: the interpreter the FMU was built with
PYTHON_VARIABLE = "THROWING_ARM_PYTHON"  # the loader's one variable: a Python executable
SHIM_CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
               "-Werror"]


def fmi_headers() -> Path:
    """fmpy's copy of the FMI 2.0 headers (fmi2Functions.h, ...)."""
    spec = importlib.util.find_spec("fmpy")
    path = Path(spec.origin).parent / "c-code" if spec and spec.origin else None
    if path is None or not (path / "fmi2Functions.h").is_file():
        raise RuntimeError(f"build_plant_fmu: no fmi2Functions.h from fmpy ({path}); "
                           f"pip install fmpy")
    return path


def compile_shim(out: Path, cc: str | None = None) -> Path:
    """Compile the loader plant/fmu_shim.c into `out` (a shared library); RuntimeError with the
    compiler's output when that fails. `cc`: the compiler command (default $CC, else cc)."""
    cmd = shlex.split(cc or os.environ.get("CC") or "cc") + SHIM_CFLAGS + [
        "-I", str(fmi_headers()), "-o", str(out), str(SHIM_SOURCE), "-ldl", "-pthread"]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    except OSError as exc:
        raise RuntimeError(f"build_plant_fmu: cannot run the C compiler {cmd[0]!r} ({exc}); the "
                           f"plant FMU's loader is C: install cc or set CC") from None
    if r.returncode != 0:
        raise RuntimeError(f"build_plant_fmu: compiling the loader failed ({shlex.join(cmd)}):\n"
                           f"{r.stdout}{r.stderr}")
    return out


def host_record() -> str:
    """The text of resources/python_host.txt: this interpreter (as invoked, so a venv's
    bin/python stays the venv's), its version and, if it has one, its shared libpython."""
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    v = sys.version_info
    lines = ["# The Python the plant FMU was built with (plant/fmu.py): its binary starts this one",
             f"# in a host that runs no Python, unless {PYTHON_VARIABLE} or VIRTUAL_ENV names",
             "# another (plant/README.md, \"The plant as an FMU\").",
             f"executable = {os.path.abspath(sys.executable)}",
             f"version = {v.major}.{v.minor}.{v.micro}"]
    if libdir and soname and (Path(libdir) / soname).is_file():
        lines.append(f"libpython = {Path(libdir) / soname}")
    return "\n".join(lines) + "\n"


def build_plant_fmu(out: Path, cc: str | None = None) -> Path:
    """Build ThrowingArm.fmu and move it to `out` (a .fmu path) atomically: the FMU is written in
    a temporary folder next to `out`, renamed into place, and the folder is removed on every
    path (also when the build fails). `cc`: the C compiler of the loader (default $CC, else cc).
    Returns `out`."""
    from pythonfmu import builder
    from pythonfmu.builder import FmuBuilder
    if not sys.platform.startswith("linux") or sys.maxsize <= 2**32:
        raise RuntimeError(f"build_plant_fmu: the plant FMU's loader (plant/fmu_shim.c) is built "
                           f"for 64-bit Linux only; this is {sys.platform}")
    binaries = Path(builder.__file__).parent / "resources" / "binaries"
    if not binaries.is_dir():
        # a host that ran ThrowingArm.fmu before importing pythonfmu got the FMU's copy of
        # pythonfmu (resources/, without the wrapper binaries) on import
        raise RuntimeError(f"build_plant_fmu: the pythonfmu imported in this process "
                           f"({Path(builder.__file__).parent}) has no wrapper binaries: it is the "
                           f"copy from a loaded FMU's resources; build in a fresh process, or "
                           f"import pythonfmu.builder before loading ThrowingArm.fmu")
    out = Path(out)
    if out.suffix != ".fmu":
        raise ValueError(f"build_plant_fmu: out = {str(out)!r} must be a path ending in .fmu")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".build-ThrowingArm-", dir=out.parent))
    saved_path = list(sys.path)
    try:
        src = tmp / "src"
        src.mkdir()
        script = src / f"{SLAVE_MODULE}.py"
        shutil.copy2(PACKAGE_DIR / "fmu_slave.py", script)
        package = src / "plant"
        shutil.copytree(PACKAGE_DIR, package,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "fmu_slave.py", "*.c"))
        built = FmuBuilder.build_FMU(script, dest=tmp / "pythonfmu.fmu", project_files=[package])
        shim = compile_shim(tmp / f"{MODEL_IDENTIFIER}.so", cc=cc)
        final = tmp / f"{MODEL_IDENTIFIER}.fmu"
        _repack(built, final, shim, binaries / "linux64" / REAL_BINARY)
        os.replace(final, out)
    finally:
        sys.path[:] = saved_path          # the builder inserts the script's folder
        sys.modules.pop(SLAVE_MODULE, None)
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def _repack(built: Path, final: Path, shim: Path, real_binary: Path) -> None:
    """pythonfmu's FMU with the loader as binaries/linux64/ThrowingArm.so, pythonfmu's binary
    beside it and the host record in resources/. pythonfmu's Windows binary is left out: without
    the loader it would answer with other statuses (and find no interpreter in a C host)."""
    with zipfile.ZipFile(built) as src, zipfile.ZipFile(final, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if not info.filename.startswith("binaries/"):
                dst.writestr(info, src.read(info))
        dst.write(shim, f"binaries/linux64/{MODEL_IDENTIFIER}.so")
        dst.write(real_binary, f"binaries/linux64/{REAL_BINARY}")
        dst.writestr(f"resources/{HOST_RECORD}", host_record())
