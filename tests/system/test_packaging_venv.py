"""The packaging tests' fresh venv (tests/helpers/packaging_helpers.py) when pytest itself runs inside a
venv at a path containing "work": it sees that venv's own packages (which a venv made with
--system-site-packages from it does not) and not the checkout."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from packaging_helpers import ROOT, base_interpreter, fresh_venv, running_import_path, site_packages

MARKER = "only_in_the_outer_venv"


def _outer_venv(tmp_path: Path) -> Path:
    """A venv like a user's: under a folder named 'work', with a package of its own (the marker)
    in its own site-packages and the running environment's packages (numpy ...) through a .pth."""
    outer = tmp_path / "work" / "project" / ".venv"
    fresh_venv(outer, with_pip=False)
    pkg = site_packages(outer) / MARKER
    pkg.mkdir()
    (pkg / "__init__.py").write_text("WHERE = 'outer venv'\n")
    return outer


def test_the_fresh_venv_made_from_inside_a_venv_sees_that_venvs_packages(tmp_path):
    outer = _outer_venv(tmp_path)
    inner = tmp_path / "work" / "fresh"
    old_style = tmp_path / "work" / "system-site"
    check = (f"import json, importlib.util, sys; print(json.dumps({{n: bool(importlib.util."
             f"find_spec(n)) for n in ({MARKER!r}, 'numpy', 'exudyn', 'fmpy', 'plant')}}))")
    code = f"""
import json, subprocess, sys
sys.path.insert(0, {str(ROOT / 'tests' / 'helpers')!r})
from packaging_helpers import fresh_venv
py = fresh_venv(__import__('pathlib').Path({str(inner)!r}), with_pip=False)
new = subprocess.run([str(py), '-c', {check!r}], capture_output=True, text=True, cwd='/')
subprocess.run([sys.executable, '-m', 'venv', '--without-pip', '--system-site-packages',
                {str(old_style)!r}], check=True)
old = subprocess.run([{str(old_style / 'bin' / 'python')!r}, '-c', {check!r}],
                     capture_output=True, text=True, cwd='/')
print(json.dumps([sys.prefix, new.stdout, new.stderr, old.stdout, old.stderr]))
"""
    r = subprocess.run([str(outer / "bin" / "python"), "-c", code], capture_output=True,
                       text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    prefix, new, new_err, old, old_err = json.loads(r.stdout.strip().splitlines()[-1])
    assert Path(prefix) == outer and "work" in prefix      # the helper ran inside the outer venv
    seen = json.loads(new)
    assert seen == {MARKER: True, "numpy": True, "exudyn": True, "fmpy": True, "plant": False}, \
        (seen, new_err)
    # the way it was done before: from inside a venv, --system-site-packages gives the base's
    assert json.loads(old)[MARKER] is False, old_err
    cfg = (inner / "pyvenv.cfg").read_text()
    assert f"home = {Path(base_interpreter()).parent}" in cfg


def test_the_running_import_path_has_no_stdlib_checkout_or_placeholder():
    paths = running_import_path()
    assert paths and all(Path(p).is_dir() for p in paths)
    assert str(ROOT) not in paths and str(ROOT / "tests") not in paths
    assert not [p for p in paths if "__editable__" in p or p.endswith(("lib-dynload", ".zip"))]
    assert any(Path(p, "numpy").is_dir() for p in paths)
    assert sys.prefix == sys.base_prefix or any(p.startswith(sys.prefix) for p in paths)
