"""The FMUs as source-code FMUs: fmpy's own builder (fmpy.build.build_platform_binary, CMake,
Release) compiles sources/ according to sources/buildDescription.xml alone, without anything from
this repository; the rebuilt FMU validates and gives the same co-simulated throw as ours (bit for
bit: no fast-math, no FMA on the default x86-64 target)."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
from fmpy import extract
from fmpy.validation import validate_fmu

from cosim.fmus import build_fmu
from cosim.controller_fmu import ControllerFMU
from cosim.master import run_throw
from cosim.scenario import load_scenario
from plant import ArmPlant

pytestmark = pytest.mark.skipif(shutil.which("cmake") is None or shutil.which("cc") is None,
                                reason="fmpy's source build needs cmake and a C compiler")


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_source_build_of_the_fmu_gives_the_same_throw(version, tmp_path):
    from fmpy.build import build_platform_binary
    from fmpy.util import create_zip_archive
    ours = build_fmu(fmi_version=version)
    unzipped = tmp_path / "fmu"
    extract(str(ours), unzipdir=str(unzipped))
    shutil.rmtree(unzipped / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, build_dir=tmp_path / "build")
    binary = "linux64" if version == 2 else "x86_64-linux"
    assert (unzipped / "binaries" / binary / "ThrowController.so").is_file()
    rebuilt = tmp_path / f"rebuilt{version}.fmu"
    create_zip_archive(rebuilt, unzipped)
    assert validate_fmu(str(rebuilt)) == []

    scenario = load_scenario()
    params = scenario.controller_parameters(2)
    traces = []
    for fmu in (ours, rebuilt):
        with ControllerFMU(fmu) as ctl:
            traces.append(run_throw(ctl, ArmPlant(scenario.plant), params))
    a, b = traces
    assert a.data.shape == b.data.shape
    assert np.array_equal(a.data, b.data, equal_nan=True)
    assert a.release_time == b.release_time and a.target_error == b.target_error
