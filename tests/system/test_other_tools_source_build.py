"""The FMUs as source-code FMUs: fmpy's own builder (fmpy.build.build_platform_binary, CMake,
Release) compiles sources/ according to sources/buildDescription.xml, without anything from this
repository and without options. fmpy's CMake project compiles the declared source files but links
none of the declared libraries (<Library name="m">) and defines nothing we do not declare, so the
rebuilt binary is not linked with libm and its maths calls (maths/libm.h) go through function
pointers that fmi2Instantiate / fmi3InstantiateCoSimulation resolve with dlopen("libm.so.6"):
it has no undefined maths symbol, loads with dlopen(RTLD_NOW) in a C host that has not loaded
libm (tests/system/harness/dlopen_host.c, as the FMU Compliance Checker loads it), validates, and
gives the same co-simulated throw as ours (bit for bit: the same libm functions, no fast-math, no
FMA on the default x86-64 target). Our own build (tools/build_fmu.py: -lm, -DTHROW_LIBM_LINKED)
calls libm directly and names it (NEEDED). Negative controls: the direct calls without -lm
("undefined symbol" in the C host, what the FMU Compliance Checker reported before), and a
libm that cannot be loaded (instantiation refused, the reason logged). The C host also sees that
a fast-math build of tools/build_fmu.py leaves the host's floating-point mode alone."""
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


def _rebuild(version: int, folder: Path, cmake_options: dict | None = None) -> Path:
    """Our FMU unpacked into folder without its binary, the binary rebuilt by fmpy from sources/
    (as fmpy does alone, or with cmake_options)."""
    from fmpy.build import build_platform_binary
    unzipped = folder / "fmu"
    extract(str(build_fmu(fmi_version=version)), unzipdir=str(unzipped))
    shutil.rmtree(unzipped / "binaries")
    (folder / "build").mkdir()
    build_platform_binary(unzipped, build_dir=folder / "build", cmake_options=cmake_options)
    return unzipped


def _library(unzipped: Path, version: int) -> Path:
    lib = unzipped / "binaries" / BINARY[version] / "ThrowController.so"
    assert lib.is_file()
    return lib


# The libm functions the C calls (maths/libm.h); sincos: what the compiler makes of sin and cos
# of the same argument in direct calls.
LIBM_FUNCTIONS = {"acos", "atan2", "cbrt", "ceil", "cos", "exp", "expm1", "floor", "fmax", "fmin", "hypot",
                  "log", "pow", "sin", "sincos", "sqrt"}


def _undefined(lib: Path) -> set[str]:
    """The undefined dynamic symbols of lib, without their versions (nm -u -D)."""
    if shutil.which("nm") is None:
        pytest.skip("no nm (binutils) to list the symbols")
    r = subprocess.run(["nm", "-u", "-D", str(lib)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return {line.split()[-1].split("@")[0] for line in r.stdout.splitlines() if line.strip()}


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def rebuilt(request, tmp_path_factory):
    """(FMI version, unpacked FMU with the binary of fmpy's plain build)."""
    v = request.param
    return v, _rebuild(v, tmp_path_factory.mktemp(f"rebuilt{v}"))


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
    """The C host's report: libm_before, libm_after, libm_end, mxcsr_changed (ints), ok or
    dlopen_error."""
    r = subprocess.run([str(host), str(library), str(version), token, *map(str, vrs), str(STEPS)],
                       capture_output=True, text=True, timeout=120)
    out = {"returncode": r.returncode, "stdout": r.stdout, "stderr": r.stderr}
    for line in r.stdout.splitlines():
        key, _, rest = line.partition("=" if "=" in line.split(" ")[0] else " ")
        out[key] = int(rest) if key in ("libm_before", "libm_after", "libm_end", "mxcsr_changed") else rest
    return out


def _token_and_torques(unzipped_or_fmu) -> tuple[str, tuple[int, int]]:
    md = read_model_description(str(unzipped_or_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return md.guid, (vr["tau1"], vr["tau2"])          # fmpy: guid is FMI 3's instantiationToken


def test_fmpy_plain_source_build_loads_in_a_c_host_without_libm(rebuilt, host, tmp_path):
    """No cmake_options: the binary needs no libm symbol at load time, loads libm itself at
    instantiation, and steps to the same torques (%.17g) as our build."""
    from fmu_helpers import fmu_binary, needed_libraries
    version, unzipped = rebuilt
    lib = _library(unzipped, version)
    undefined = _undefined(lib)
    assert not undefined & LIBM_FUNCTIONS, sorted(undefined & LIBM_FUNCTIONS)
    assert {"dlopen", "dlsym"} <= undefined
    needed = needed_libraries(lib)
    token, vrs = _token_and_torques(unzipped)
    theirs = run_host(host, lib, version, token, vrs)
    assert theirs["returncode"] == 0, theirs
    assert theirs["libm_before"] == 0
    if needed is not None:
        assert "libm.so.6" not in needed, needed
        assert theirs["libm_after"] == 0, theirs                      # loading brought no libm in
    assert theirs["libm_end"] == 1, theirs                              # instantiation did
    assert theirs["ok"].startswith(f"steps={STEPS} ")
    ours = run_host(host, fmu_binary(build_fmu(fmi_version=version), tmp_path), version, token, vrs)
    assert ours["returncode"] == 0 and ours["libm_before"] == 0 and ours["libm_after"] == 1, ours
    assert theirs["ok"] == ours["ok"]                                  # the same torques, %.17g


@pytest.mark.parametrize("version", [2, 3])
def test_our_build_links_libm_and_calls_it_directly(version, host, tmp_path):
    from fmu_helpers import fmu_binary, needed_libraries
    lib = fmu_binary(build_fmu(fmi_version=version), tmp_path)
    needed = needed_libraries(lib)
    if needed is not None:
        assert "libm.so.6" in needed, needed
    undefined = _undefined(lib)
    assert {"sin", "cos", "sqrt", "atan2"} <= undefined, sorted(undefined & LIBM_FUNCTIONS)
    assert "dlopen" not in undefined and "dlsym" not in undefined


def test_direct_maths_calls_without_libm_do_not_load_in_the_c_host(host, tmp_path):
    """Negative control: fmpy's build told that libm is linked (THROW_LIBM_LINKED: direct calls)
    when it is not: the C host cannot load the binary ("undefined symbol"), which is what the
    FMU Compliance Checker reported before maths/libm.h."""
    from fmu_helpers import needed_libraries
    unzipped = _rebuild(2, tmp_path, {"CMAKE_C_FLAGS:STRING": "-DTHROW_LIBM_LINKED"})
    lib = _library(unzipped, 2)
    needed = needed_libraries(lib)
    if needed is not None and "libm.so.6" in needed:
        pytest.skip("this fmpy links libm by itself")
    assert _undefined(lib) & LIBM_FUNCTIONS
    token, vrs = _token_and_torques(unzipped)
    r = run_host(host, lib, 2, token, vrs)
    assert r["returncode"] == 3 and "undefined symbol" in r["dlopen_error"], r


@pytest.mark.parametrize("version", [2, 3])
def test_a_libm_that_cannot_be_loaded_refuses_instantiation_with_the_reason(version, host, tmp_path):
    """The run-time resolution pointed at a library that does not exist: the binary loads, the
    instantiate function logs why and returns NULL (no crash, no later call)."""
    from fmu_helpers import fmu_binary
    fmu = builder().build(tmp_path / "nolibm.fmu", fmi_version=version,
                          cflags=["-UTHROW_LIBM_LINKED", '-DTHROW_LIBM_SONAME="libthrow-no-libm.so.0"'])
    token, vrs = _token_and_torques(fmu)
    r = run_host(host, fmu_binary(fmu, tmp_path / "x"), version, token, vrs)
    name = "fmi3InstantiateCoSimulation" if version == 3 else "fmi2Instantiate"
    assert r["returncode"] == 4 and f"failed {name}" in r["stdout"], r
    assert f"{name}: cannot load the C maths library libthrow-no-libm.so.0" in r["stderr"], r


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
