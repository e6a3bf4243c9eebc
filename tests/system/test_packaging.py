"""A real package: a wheel carries the C sources, and a plain (non-editable) install into a fresh
venv runs the README's main job outside the checkout, building the FMU into a per-user cache."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from packaging_helpers import fresh_venv

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", str(ROOT), "-w", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    (whl,) = out.glob("throwing_robot-*.whl")
    return whl


def test_the_wheel_carries_every_source_the_fmus_are_built_from(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    src = ROOT / "controller_fmu_src"
    needed = [f"controller_fmu_src/{p.relative_to(src).as_posix()}" for p in src.rglob("*")
              if p.suffix in (".c", ".h", ".py")]
    assert needed and not [n for n in needed if n not in names]
    for n in ("cosim/data/paper.toml", "plant/fmu_slave.py", "plant/fmu_shim.c", "cosim/cli.py",
              "plant/arm.py"):
        assert n in names, n


def test_a_plain_install_in_a_fresh_venv_runs_the_main_job_outside_the_checkout(wheel, tmp_path):
    venv = tmp_path / "venv"
    # the venv sees the running environment's packages (a venv's too: tests/helpers/packaging_helpers.py)
    # but not the checkout; the project itself is installed from the wheel, not editable
    py = fresh_venv(venv)
    cosim = venv / "bin" / "cosim"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(wheel)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "THROWING_ROBOT_FMU_DIR")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    where = subprocess.run([str(py), "-c", "import cosim, controller_fmu_src; print(cosim.__file__); "
                            "print(controller_fmu_src.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True, timeout=120)
    assert where.returncode == 0, where.stderr
    assert all(str(venv) in line for line in where.stdout.split()), where.stdout
    r = subprocess.run([str(cosim), "throw"], cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "target error e = y_e - y_hit: measured" in r.stdout
    assert (tmp_path / "cache" / "throwing-robot" / "fmus" / "ThrowController.fmu").is_file()
    r = subprocess.run([str(cosim), "experiment", "--throws", "1", "--no-progress", "--out", "exp"], cwd=work,
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert json.loads((work / "exp" / "run.json").read_text())["status"] == "complete"
    assert not (work / "fmus").exists(), "nothing is built into the working directory"
