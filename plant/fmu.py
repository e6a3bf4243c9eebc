"""Build the plant FMU (ThrowingArm, FMI 2.0 co-simulation) with pythonfmu's builder.

    from plant.fmu import build_plant_fmu
    build_plant_fmu(Path("fmus/ThrowingArm.fmu"))

The FMU's resources hold the slave (plant/fmu_slave.py), the plant package and pythonfmu's Python
files; its binary is pythonfmu's, which runs the slave in the host's Python interpreter, so a host
needs Python with numpy and exudyn (plant/README.md, "The plant as an FMU").
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
SLAVE_MODULE = "throwing_arm_slave"   # the slave's module name inside the FMU (resources/)


def build_plant_fmu(out: Path) -> Path:
    """Build ThrowingArm.fmu and move it to `out` (a .fmu path) atomically: the FMU is written in
    a temporary folder next to `out`, renamed into place, and the folder is removed on every
    path (also when the build fails). Returns `out`."""
    from pythonfmu import builder
    from pythonfmu.builder import FmuBuilder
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
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "fmu_slave.py"))
        built = FmuBuilder.build_FMU(script, dest=tmp / "ThrowingArm.fmu", project_files=[package])
        os.replace(built, out)
    finally:
        sys.path[:] = saved_path          # the builder inserts the script's folder
        sys.modules.pop(SLAVE_MODULE, None)
        shutil.rmtree(tmp, ignore_errors=True)
    return out
