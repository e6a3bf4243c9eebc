"""Building the FMUs: the controller FMU from its C sources, on demand, ThrowController.fmu (FMI 2.0) or
ThrowController3.fmu (FMI 3.0, `fmi_version=3`).

The sources are the package `controller_fmu_src` (installed with the project, so a wheel or a
plain `pip install .` carries them). Where the FMUs go:
- in a checkout of the repository: its `fmus/` folder;
- in an installed package: a per-user cache, `$XDG_CACHE_HOME/throwing-robot/fmus/` (default
  `~/.cache/...`), since site-packages may be read-only;
- `$THROWING_ROBOT_FMU_DIR` overrides both.
`build_fmu()` rebuilds when the FMU is missing or its sources changed: a digest of every source
(the C files of all the rooms of controller_fmu_src, the variable table with the start values,
the generator) is kept beside the FMU in `<name>.fmu.sources`. The work is done by
controller_fmu_src/tools/build_fmu.py (standard library and a C compiler; it reads nothing outside
controller_fmu_src), which this module loads.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent.parent        # the checkout, or site-packages
SRC_DIR = PACKAGE_ROOT / "controller_fmu_src"
FMI_VERSIONS = (2, 3)
NAMES = {2: "ThrowController.fmu", 3: "ThrowController3.fmu"}


def builder():
    """controller_fmu_src/tools/build_fmu.py as a module: `generate(dir)`, `sources(v)`, `source_paths(v,
    dir)`, `include_dirs(dir)`, `table()`, `build(...)` (for tests and tools that compile the C
    sources themselves)."""
    path = SRC_DIR / "tools" / "build_fmu.py"
    spec = importlib.util.spec_from_file_location("throw_controller_build_fmu", path)
    if spec is None or spec.loader is None or not path.is_file():
        raise FileNotFoundError(f"controller sources not found: {path} (a broken installation? "
                                "reinstall the package)")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_builder = builder


def _check_version(fmi_version) -> int:
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    return int(fmi_version)


def in_checkout() -> bool:
    """True when running from a checkout of the repository (not an installed package)."""
    return (PACKAGE_ROOT / "pyproject.toml").is_file() and (PACKAGE_ROOT / "controller_fmu_src").is_dir()


def fmu_dir() -> Path:
    """The folder the built FMUs live in (see the module docstring)."""
    if os.environ.get("THROWING_ROBOT_FMU_DIR"):
        return Path(os.environ["THROWING_ROBOT_FMU_DIR"])
    if in_checkout():
        return PACKAGE_ROOT / "fmus"
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "throwing-robot" / "fmus"


def fmu_path(fmi_version: int = 2) -> Path:
    """Where the controller FMU of that FMI version (2 or 3) is (or will be) built."""
    return fmu_dir() / NAMES[_check_version(fmi_version)]


def _sources() -> list[Path]:
    """Every file of controller_fmu_src and its subfolders the FMU is made from."""
    return sorted(p for p in SRC_DIR.rglob("*") if p.suffix in (".c", ".h", ".py", ".txt") and p.is_file()
                  and "__pycache__" not in p.parts)


def sources_digest() -> str:
    """SHA-256 over the paths (relative to the package root) and contents of every file the FMU
    is made from."""
    h = hashlib.sha256()
    for p in _sources():
        h.update(p.relative_to(PACKAGE_ROOT).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def _digest_file(path: Path) -> Path:
    return path.with_name(path.name + ".sources")


def is_stale(path: Path | None = None, fmi_version: int = 2) -> bool:
    """True when the FMU is missing or was built from other sources than the current ones."""
    path = Path(path or fmu_path(fmi_version))
    if not path.is_file():
        return True
    try:
        return _digest_file(path).read_text().strip() != sources_digest()
    except OSError:
        return True


def build_fmu(force: bool = False, out: Path | None = None, cc: str | None = None, verbose: bool = False,
              fmi_version: int = 2) -> Path:
    """Path of an up-to-date controller FMU of that FMI version (2 or 3), compiling it first if
    needed (RuntimeError on failure, OSError if the folder cannot be written)."""
    fmi_version = _check_version(fmi_version)
    path = Path(out or fmu_path(fmi_version))
    if force or is_stale(path, fmi_version):
        digest = sources_digest()
        path.parent.mkdir(parents=True, exist_ok=True)
        builder().build(path, cc=cc, verbose=verbose, fmi_version=fmi_version)
        from cosim.files import atomic_write
        atomic_write(_digest_file(path), lambda f: f.write(digest.encode() + b"\n"))
    return path


def controller_fmu(fmi_version: int = 2, fmu: str | Path | None = None) -> Path:
    """The controller FMU to use: `fmu` if given, else the one built from the sources (built now
    if missing or stale)."""
    if fmu is not None:
        path = Path(fmu)
        if not path.is_file():
            raise FileNotFoundError(f"controller FMU not found: {path} (build it with `cosim build`)")
        return path
    return build_fmu(fmi_version=fmi_version)
