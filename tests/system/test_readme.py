"""The README is for users: short, every link resolves, every command it names exists, its Python
API block and the example scripts run as written."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_is_short():
    assert len(README.read_text().splitlines()) <= 200


def test_every_relative_link_of_the_readme_resolves():
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", README.read_text())
    local = [l for l in links if not re.match(r"^[a-z]+://", l)]
    assert local, "the README links the rooms and the docs"
    missing = [l for l in local if not (REPO / l).exists()]
    assert not missing, missing


def test_the_quick_start_is_two_commands_and_ci_runs_the_second():
    quick = _blocks("sh")[0].strip().splitlines()
    assert len(quick) == 2 and quick[0].startswith("pip install . && cosim experiment")
    test_command = quick[1].split("#")[0].strip()
    assert test_command in (REPO / ".ci" / "run").read_text()


def test_every_command_of_the_readme_exists_and_has_help():
    from cosim.cli import SUBCOMMANDS
    named = set(re.findall(r"^\| `cosim ([a-z-]+)", README.read_text(), flags=re.M))
    assert named == set(SUBCOMMANDS), f"the README's table names {sorted(named)}, the CLI has {sorted(SUBCOMMANDS)}"
    for name in sorted(named):
        done = subprocess.run([sys.executable, "-m", "cosim.cli", name, "--help"], capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 0 and "usage: cosim" in done.stdout, (name, done.stderr[-500:])


def test_the_python_api_block_runs_as_written(tmp_path, monkeypatch, fmu_file):
    code = _blocks("python")[0]
    shutil.copytree(REPO / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    space: dict = {"__name__": "__main__"}
    exec(compile(code, "README.md", "exec"), space)      # noqa: S102 - the README's own code
    assert abs(space["throw"].target_error) < 0.05
    assert (tmp_path / "throw.png").is_file() and (tmp_path / "runs/paper/report.html").is_file()
    assert space["camp"].complete and space["cal"].stiffness > 0 and space["design"].plan.t_r > 0


@pytest.mark.parametrize("script", ["step_plant.py", "drive_controller_fmu.py"])
def test_the_examples_run_and_throw_to_the_plane(script, fmu_file):
    done = subprocess.run([sys.executable, str(REPO / "examples" / script), str(fmu_file)], capture_output=True,
                          text=True, timeout=300, cwd=REPO)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "hit" in done.stdout.splitlines()[-1], done.stdout
    assert len((REPO / "examples" / script).read_text().splitlines()) <= 40
