"""A fresh virtual environment that sees the running environment's packages but not the checkout,
for the packaging tests (tests/system/test_packaging.py, tests/system/test_packaging_venv.py).

`python -m venv --system-site-packages` is no way to get one when the tests themselves run in a
venv: a venv made from a venv's python is based on the base interpreter, so it sees the base's
site-packages, not the venv's (numpy, exudyn ... are missing there). So the fresh venv is made
from the base interpreter without system site-packages, and a .pth file in it lists the running
environment's import path (as a new process of its interpreter starts with it: not what this
process added at run time, such as a loaded FMU's resources/) minus the standard library and the
checkout: the fresh venv's own
site-packages (where the tests install the wheel) comes first, then the running environment's,
in its order. The lines are plain folders, so .pth files in them are not run, and an editable
install of the project (a finder installed by a .pth) is not seen. Nothing depends on where the
checkout or the environments are.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PTH_NAME = "_running_environment.pth"


def base_interpreter() -> str:
    """The interpreter the running one is based on (itself outside a venv)."""
    return getattr(sys, "_base_executable", None) or sys.executable


def running_import_path() -> list[str]:
    """The sys.path a new process of the running interpreter starts with (no PYTHONPATH, in a
    neutral folder), without the standard library, the working directory, zip archives,
    editable-install placeholders and the checkout itself."""
    def real(p: str) -> str:
        return os.path.realpath(p)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    fresh = subprocess.run([sys.executable, "-c", "import json, sys; print(json.dumps(sys.path))"],
                           capture_output=True, text=True, check=True, env=env, timeout=120,
                           cwd=os.path.dirname(sys.executable))
    paths = sysconfig.get_paths()
    stdlib = {real(paths[k]) for k in ("stdlib", "platstdlib") if paths.get(k)}
    stdlib |= {os.path.join(p, "lib-dynload") for p in stdlib}
    out = []
    for p in json.loads(fresh.stdout):
        if not p or "__editable__" in p or not os.path.isdir(p):
            continue
        r = real(p)
        if r in stdlib or r == real(str(ROOT)) or r == real(str(ROOT / "tests")) or r in out:
            continue
        out.append(r)
    return out


def site_packages(venv: Path) -> Path:
    """The site-packages folder of a venv (POSIX layout)."""
    (sp,) = (venv / "lib").glob("python3*/site-packages")
    return sp


def fresh_venv(venv: Path, with_pip: bool = True, timeout: float = 300) -> Path:
    """Make `venv` from the base interpreter, seeing the running environment's packages through
    a .pth file (see the module's docstring); returns its python."""
    cmd = [base_interpreter(), "-m", "venv", str(venv)]
    if not with_pip:
        cmd.insert(3, "--without-pip")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    subprocess.run(cmd, check=True, timeout=timeout, env=env, capture_output=True)
    (site_packages(venv) / PTH_NAME).write_text("".join(p + "\n" for p in running_import_path()))
    return venv / "bin" / "python"
