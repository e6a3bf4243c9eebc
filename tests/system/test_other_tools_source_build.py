"""The FMUs as source-code FMUs: fmpy's own builder (fmpy.build.build_platform_binary, CMake,
Release) compiles sources/ according to sources/buildDescription.xml, without anything from this
repository. fmpy's CMake project compiles the declared source files but links none of the
declared libraries (<Library name="m">), so the libraries go in as cmake_options
(tools/build_fmu.py cmake_options_for): the rebuilt binary then names libm (NEEDED), loads with
dlopen(RTLD_NOW) in a C host that has not loaded libm (tests/system/harness/dlopen_host.c, as the
FMU Compliance Checker loads it), validates, and gives the same co-simulated throw as ours (bit
for bit: no fast-math, no FMA on the default x86-64 target). Without the libraries it loads only
in hosts that have libm already (Python): the negative control. The C host also sees that a
fast-math build of tools/build_fmu.py leaves the host's floating-point mode alone."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.validation import validate_fmu

from cosim.fmus import build_fmu, builder
from cosim.controller_fmu import ControllerFMU
from cosim.master import run_throw
from cosim.scenario import load_scenario
from plant import ArmPlant

HOST_C = Path(__file__).resolve().parent / "harness" / "dlopen_host.c"
BINARY = {2: "linux64", 3: "x86_64-linux"}
STEPS = 60
pytestmark = [pytest.mark.skipif(shutil.which("cmake") is None or shutil.which("cc") is None,
                                 reason="fmpy's source build needs cmake and a C compiler"),
              pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ELF and dlopen")]


def _rebuild(version: int, folder: Path, with_libraries: bool) -> Path:
    """Our FMU unpacked into folder without its binary, the binary rebuilt by fmpy from sources/
    (with the libraries of its buildDescription.xml as cmake_options, or as fmpy does alone)."""
    from fmpy.build import build_platform_binary
    unzipped = folder / "fmu"
    extract(str(build_fmu(fmi_version=version)), unzipdir=str(unzipped))
    shutil.rmtree(unzipped / "binaries")
    options = builder().cmake_options_for(unzipped) if with_libraries else None
    (folder / "build").mkdir()
    build_platform_binary(unzipped, build_dir=folder / "build", cmake_options=options)
    return unzipped


def _library(unzipped: Path, version: int) -> Path:
    lib = unzipped / "binaries" / BINARY[version] / "ThrowController.so"
    assert lib.is_file()
    return lib


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def rebuilt(request, tmp_path_factory):
    """(FMI version, unpacked FMU with fmpy's binary linked with the declared libraries)."""
    v = request.param
    return v, _rebuild(v, tmp_path_factory.mktemp(f"rebuilt{v}"), with_libraries=True)


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    """dlopen_host, linked with the C library only (built without -lm)."""
    exe = tmp_path_factory.mktemp("host") / "dlopen_host"
    cmd = ["cc", "-std=c99", "-D_POSIX_C_SOURCE=200112L", "-O1", "-Wall", "-Wextra", "-Werror",
           "-I", str(builder().fmi_header_dir()), str(HOST_C), "-o", str(exe), "-ldl"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    from fmu_helpers import needed_libraries
    needed = needed_libraries(exe)
    assert needed is None or not any(n.startswith("libm.") for n in needed), needed
    return exe


def run_host(host: Path, library: Path, version: int, token: str, vrs) -> dict:
    """The C host's report: libm_before, libm_after, mxcsr_changed (ints), ok or dlopen_error."""
    r = subprocess.run([str(host), str(library), str(version), token, *map(str, vrs), str(STEPS)],
                       capture_output=True, text=True, timeout=120)
    out = {"returncode": r.returncode, "stdout": r.stdout, "stderr": r.stderr}
    for line in r.stdout.splitlines():
        key, _, rest = line.partition("=" if "=" in line.split(" ")[0] else " ")
        out[key] = int(rest) if key in ("libm_before", "libm_after", "mxcsr_changed") else rest
    return out


def _token_and_torques(unzipped_or_fmu) -> tuple[str, tuple[int, int]]:
    md = read_model_description(str(unzipped_or_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return md.guid, (vr["tau1"], vr["tau2"])          # fmpy: guid is FMI 3's instantiationToken


def test_the_build_description_libraries_become_cmake_options(rebuilt):
    _, unzipped = rebuilt
    assert builder().cmake_options_for(unzipped) == {"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"}
    (unzipped / "sources" / "buildDescription.xml").rename(unzipped / "sources" / "moved.xml")
    try:
        with pytest.raises(RuntimeError, match="buildDescription.xml"):
            builder().cmake_options_for(unzipped)
    finally:
        (unzipped / "sources" / "moved.xml").rename(unzipped / "sources" / "buildDescription.xml")


def test_fmpy_source_build_names_libm_and_loads_in_a_c_host_without_it(rebuilt, host, tmp_path):
    from fmu_helpers import fmu_binary, needed_libraries
    version, unzipped = rebuilt
    lib = _library(unzipped, version)
    needed = needed_libraries(lib)
    if needed is not None:
        assert "libm.so.6" in needed, needed
    token, vrs = _token_and_torques(unzipped)
    theirs = run_host(host, lib, version, token, vrs)
    assert theirs["returncode"] == 0, theirs
    assert theirs["libm_before"] == 0 and theirs["libm_after"] == 1   # the library brought libm in
    assert theirs["ok"].startswith(f"steps={STEPS} ")
    ours = run_host(host, fmu_binary(build_fmu(fmi_version=version), tmp_path), version, token, vrs)
    assert ours["returncode"] == 0 and ours["libm_before"] == 0 and ours["libm_after"] == 1, ours
    assert theirs["ok"] == ours["ok"]                                  # the same torques, %.17g


def test_without_the_declared_libraries_the_binary_needs_a_host_with_libm(host, tmp_path):
    """Negative control: fmpy's plain build links no libm; the C host cannot load the binary
    ("undefined symbol"), which is what the FMU Compliance Checker reported."""
    from fmu_helpers import needed_libraries
    unzipped = _rebuild(2, tmp_path, with_libraries=False)
    lib = _library(unzipped, 2)
    needed = needed_libraries(lib)
    if needed is not None and "libm.so.6" in needed:
        pytest.skip("this fmpy links libm by itself")
    token, vrs = _token_and_torques(unzipped)
    r = run_host(host, lib, 2, token, vrs)
    assert r["returncode"] == 3 and "undefined symbol" in r["dlopen_error"], r


def test_fmpy_source_build_of_the_fmu_gives_the_same_throw(rebuilt, tmp_path):
    from fmpy.util import create_zip_archive
    version, unzipped = rebuilt
    rebuilt_fmu = tmp_path / f"rebuilt{version}.fmu"
    create_zip_archive(rebuilt_fmu, unzipped)
    assert validate_fmu(str(rebuilt_fmu)) == []

    scenario = load_scenario()
    params = scenario.controller_parameters(2)
    traces = []
    for fmu in (build_fmu(fmi_version=version), rebuilt_fmu):
        with ControllerFMU(fmu) as ctl:
            traces.append(run_throw(ctl, ArmPlant(scenario.plant), params))
    a, b = traces
    assert a.data.shape == b.data.shape
    assert np.array_equal(a.data, b.data, equal_nan=True)
    assert a.release_time == b.release_time and a.target_error == b.target_error


@pytest.mark.skipif(not re.match(r"x86_64|i\d86|amd64", __import__("platform").machine().lower()),
                    reason="the SSE control word (MXCSR) is x86's")
def test_a_fast_math_build_leaves_the_hosts_floating_point_mode_alone(host, tmp_path):
    """tools/build_fmu.py --cflags compiles with the flags and links without them: no
    crtfastmath.o, whose constructor (GCC < 13 links it into shared libraries too) would set
    flush-to-zero and denormals-are-zero for the whole host. The same flags given to the one
    compile-and-link command (as --cc "gcc -ffast-math" does) do change it: the negative control,
    where the compiler links crtfastmath.o into shared libraries."""
    from fmu_helpers import fmu_binary
    cc = shutil.which("gcc") or "cc"
    fast = builder().build(tmp_path / "fast.fmu", cc=cc, fmi_version=2, cflags=["-O3", "-ffast-math"])
    token, vrs = _token_and_torques(fast)
    r = run_host(host, fmu_binary(fast, tmp_path / "a"), 2, token, vrs)
    assert r["returncode"] == 0 and r["mxcsr_changed"] == 0, r
    linked = builder().build(tmp_path / "linked.fmu", cc=f"{cc} -O3 -ffast-math", fmi_version=2)
    r = run_host(host, fmu_binary(linked, tmp_path / "b"), 2, token, vrs)
    assert r["returncode"] == 0, r
    probe = subprocess.run([cc, "-print-file-name=crtfastmath.o"], capture_output=True, text=True).stdout.strip()
    if r["mxcsr_changed"] == 0:
        pytest.skip(f"{cc} links no crtfastmath.o into shared libraries ({probe}): nothing to guard against")
    assert r["mxcsr_changed"] == 1
