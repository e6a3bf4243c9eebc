"""One control sample's FMU exchange in one C call (cosim/exchange.c), for the lean sampler of
cosim.controller_fmu.ControllerFMU (the master's hot loop).

The four FMI calls of a sample (setReal, doStep, getReal, getBoolean) cost about 0.4 us each
through ctypes, more than the controller's sample itself; exchange.c makes them from C, one
ctypes call a sample, with the same arguments, in the same order, every one whatever the others
return. The library is compiled on first use with the C compiler the FMU is built with ($CC or
cc) into the FMUs' folder (cosim.fmus.fmu_dir), named by a digest of exchange.c; without a
compiler, or if the folder cannot be written, `library()` is None and the sampler makes the four
calls from Python (the same values).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

SOURCE = Path(__file__).resolve().with_name("exchange.c")
_SUFFIX = ".dll" if sys.platform == "win32" else ".dylib" if sys.platform == "darwin" else ".so"
_state: dict = {}     # "lib": the loaded library or None once tried; "error": why None


class Exchange(ctypes.Structure):
    """exchange_t of exchange.c."""
    _fields_ = [("component", ctypes.c_void_p),
                ("set_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("get_real", ctypes.c_void_p), ("get_bool", ctypes.c_void_p),
                ("vr_in", ctypes.c_void_p), ("n_in", ctypes.c_size_t), ("u", ctypes.c_void_p),
                ("h", ctypes.c_double),
                ("vr_tau", ctypes.c_void_p), ("n_tau", ctypes.c_size_t), ("tau", ctypes.c_void_p),
                ("vr_rel", ctypes.c_void_p), ("rel", ctypes.c_void_p),
                ("step_out", ctypes.c_void_p), ("step_time", ctypes.c_void_p)]


def library_path() -> Path:
    from cosim.fmus import fmu_dir
    digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:16]
    return fmu_dir() / f"exchange-{digest}{_SUFFIX}"


def _compile(out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=out.stem + ".", suffix=_SUFFIX, dir=out.parent)
    os.close(fd)
    try:
        cc = shlex.split(os.environ.get("CC", "cc"))
        run = subprocess.run(cc + ["-std=c99", "-O2", "-fPIC", "-shared", "-o", tmp, str(SOURCE)],
                             capture_output=True, text=True, timeout=120)
        if run.returncode != 0:
            raise RuntimeError(f"{' '.join(cc)} failed on {SOURCE.name}: {run.stderr.strip()[:500]}")
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def library():
    """The exchange library (ctypes.PyDLL: the GIL stays held, as for the FMU's own calls in the
    sampler), compiled if missing; None if it cannot be had (`error()` says why)."""
    if "lib" not in _state:
        lib = None
        try:
            path = library_path()
            if not path.is_file():
                _compile(path)
            lib = ctypes.PyDLL(str(path))
            for name in ("exchange_fmi2", "exchange_fmi3"):
                fn = getattr(lib, name)
                fn.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 6
                fn.restype = ctypes.c_int
        except (OSError, RuntimeError, subprocess.SubprocessError, AttributeError) as exc:
            _state["error"] = f"{type(exc).__name__}: {exc}"
            lib = None
        _state["lib"] = lib
    return _state["lib"]


def error() -> str | None:
    """Why library() is None (after it was tried), else None."""
    return _state.get("error")
