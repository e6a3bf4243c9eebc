"""The two other builds of the controller's rooms: the FMU's flat sources/ folder with its
buildDescription.xml (valid against the FMI 3 schema, every .c file of the FMU, libm declared;
fmpy's own source build is tests/system/test_other_tools_source_build.py) and controller_fmu_src's
CMakeLists.txt, whose libraries export only the FMI functions and, put into the FMU in place of
ours, give the same co-simulated throw bit for bit."""
from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.fmus import build_fmu, builder
from cosim.controller_fmu import ControllerFMU
from cosim.master import run_throw
from cosim.scenario import load_scenario

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"
BINARY = {2: "binaries/linux64/ThrowController.so", 3: "binaries/x86_64-linux/ThrowController.so"}


@pytest.mark.parametrize("version", [2, 3])
def test_sources_folder_is_flat_and_the_build_description_is_complete(version, tmp_path):
    from fmpy.model_description import read_build_description
    fmu = build_fmu(fmi_version=version)
    (config,) = read_build_description(str(fmu), validate=True)      # the FMI 3 schema
    (files,) = config.sourceFileSets
    b = builder()
    assert files.sourceFiles == b.sources(version)
    assert files.language == "C99"
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        sources = {n[len("sources/"):] for n in names if n.startswith("sources/")}
        root = ET.fromstring(z.read("sources/buildDescription.xml"))
    assert all("/" not in n for n in sources)
    ours = b.source_paths(version, tmp_path) + b.header_paths(tmp_path)
    assert sources == {p.name for p in ours} | {"buildDescription.xml"}
    (lib,) = root.iter("Library")
    assert (lib.get("name"), lib.get("external")) == ("m", "true")


@pytest.fixture(scope="module")
def cmake_build(tmp_path_factory):
    if shutil.which("cmake") is None or shutil.which("cc") is None:
        pytest.skip("the CMake build needs cmake and a C compiler")
    out = tmp_path_factory.mktemp("cmake")
    for cmd in (["cmake", "-S", str(SRC), "-B", str(out), f"-DPython3_EXECUTABLE={sys.executable}",
                 "-DCMAKE_BUILD_TYPE=Release"], ["cmake", "--build", str(out), "-j", "2"]):
        r = subprocess.run(cmd, capture_output=True, text=True)
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return out


@pytest.mark.parametrize("version", [2, 3])
def test_cmake_builds_both_libraries_with_the_fmi_symbols_only(cmake_build, version):
    lib = cmake_build / f"fmi{version}" / "ThrowController.so"
    assert lib.is_file()
    if shutil.which("nm") is None:
        pytest.skip("nm (binutils) not installed")
    out = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True,
                         check=True).stdout
    syms = {line.split()[-1] for line in out.splitlines() if line.split()[-2] in "TDB"}
    assert syms and all(s.startswith(f"fmi{version}") for s in syms), syms
    assert {"fmi2DoStep", "fmi2Instantiate"} <= syms if version == 2 else {"fmi3DoStep"} <= syms


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ELF shared libraries")
@pytest.mark.parametrize("version", [2, 3])
def test_both_builds_name_libm_in_the_library(cmake_build, version, tmp_path):
    """tools/build_fmu.py and the CMake build link libm: NEEDED libm.so.6, so a C host's
    dlopen(RTLD_NOW) resolves sin, cos, ... without having loaded libm itself."""
    from fmu_helpers import fmu_binary, needed_libraries
    ours = fmu_binary(build_fmu(fmi_version=version), tmp_path)
    theirs = cmake_build / f"fmi{version}" / "ThrowController.so"
    for lib in (ours, theirs):
        needed = needed_libraries(lib)
        if needed is None:
            pytest.skip("readelf (binutils) not installed")
        assert "libm.so.6" in needed and "libc.so.6" in needed, (lib, needed)
        assert set(needed) <= {"libm.so.6", "libc.so.6"}, (lib, needed)      # nothing else


@pytest.mark.parametrize("version", [2, 3])
def test_the_cmake_binary_gives_the_same_throw(cmake_build, version, tmp_path):
    ours = build_fmu(fmi_version=version)
    theirs = tmp_path / f"cmake{version}.fmu"
    with zipfile.ZipFile(ours) as src, zipfile.ZipFile(theirs, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == BINARY[version]:
                data = (cmake_build / f"fmi{version}" / "ThrowController.so").read_bytes()
            dst.writestr(item, data)
    from plant import ArmPlant
    scenario = load_scenario()
    params = scenario.controller_parameters(2)
    traces = []
    for fmu in (ours, theirs):
        with ControllerFMU(fmu) as ctl:
            traces.append(run_throw(ctl, ArmPlant(scenario.plant), params))
    a, b = traces
    assert a.data.shape == b.data.shape
    assert np.array_equal(a.data, b.data, equal_nan=True)
    assert a.release_time == b.release_time and a.target_error == b.target_error
