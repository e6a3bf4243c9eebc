"""ThrowingArm.fmu in a C host: tests/plant/harness/plant_host_fmi2.c, a plain program (dlopen with
RTLD_NOW, no Python in the process, nothing linked but libc), run in a subprocess whose
environment is only PATH and HOME plus, per case, the activated venv's variables or the one
documented variable THROWING_ARM_PYTHON. It steps the demo throw with the torques ArmPlant was
given and must read what ArmPlant gave, bit for bit; without a usable Python it must fail with a
logged reason and a NULL instance, never a crash."""
from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from plant import ArmPlant, PlantConfig, rigid_parameters
from plant.fmu import build_plant_fmu
from plant_helpers import DemoThrow, Reference, demo_torque

HARNESS = Path(__file__).resolve().parent / "harness" / "plant_host_fmi2.c"
SSP_HOST = Path(__file__).resolve().parents[1] / "system" / "harness" / "cosim_ssp_host.c"
OUTPUTS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m", "theta1", "theta2", "omega1", "omega2",
           "object_x", "object_y", "object_xdot", "object_ydot", "target_error")
STATUS = {"held": 0, "pending": 1, "hit": 2, "landed": 3, "away": 4, "timeout": 5}
IN_VENV = sys.prefix != sys.base_prefix


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = shutil.which(os.environ.get("CC", "cc"))
    assert cc, "a C compiler (cc) is needed, as for building the FMUs"
    headers = Path(importlib.util.find_spec("fmpy").origin).parent / "c-code"
    exe = tmp_path_factory.mktemp("host") / "plant_host_fmi2"
    subprocess.run([cc, "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O2", "-Wall", "-Wextra",
                    "-Werror", "-I", str(headers), "-o", str(exe), str(HARNESS), "-ldl"],
                   check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    path = build_plant_fmu(tmp_path_factory.mktemp("fmu") / "ThrowingArm.fmu")
    md = read_model_description(str(path))
    unzipped = extract(str(path), unzipdir=str(tmp_path_factory.mktemp("unzipped")))
    return md, Path(unzipped)


def _vrs(md, names):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return ",".join(str(vr[n]) for n in names)


def recorded_throw(cfg=PlantConfig()):
    """The demo throw on ArmPlant: per sample (tau1, tau2, release_delay, release) and after the
    step the outputs (as the FMU names them) and the flight status."""
    plant, d = ArmPlant(cfg), DemoThrow()
    ref, p = Reference(cfg, d), rigid_parameters(cfg)
    k_r = round(ref.t_r / cfg.sample_period_s)
    inputs, outputs = [], []
    for k in range(134):
        tau = demo_torque(p, ref, d, k * cfg.sample_period_s, plant.sensors())
        plant.step((tau[0], tau[1]), release=k == k_r)
        s, r = plant.state(), plant.flight_result()
        inputs.append((float(tau[0]), float(tau[1]), 0.0, int(k == k_r)))
        outputs.append(list(plant.sensors()) + [getattr(s, n) for n in OUTPUTS[4:12]]
                       + [r.target_error if r.hit else 0.0, STATUS[r.status]])
    return inputs, np.array(outputs)


def run_host(host, fmu, env, inputs=(), n=0, step=0.006, params=()):
    md, unzipped = fmu
    args = [str(host), f"dir={unzipped}", "id=ThrowingArm", f"guid={md.guid}", f"step={step!r}",
            f"n={n}", "real_in=" + _vrs(md, ("tau1", "tau2", "release_delay")),
            "bool_in=" + _vrs(md, ("release",)), "real_out=" + _vrs(md, OUTPUTS),
            "int_out=" + _vrs(md, ("flight_status",))]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args += [f"real={vr[k]}:{v!r}" for k, v in params]
    stdin = "".join(f"{a!r} {b!r} {c!r} {d}\n" for a, b, c, d in inputs)
    return subprocess.run(args, input=stdin, env=env, capture_output=True, text=True, timeout=300,
                          cwd="/")


def clean_env(**extra):
    return {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": os.environ.get("HOME", "/"),
            **extra}


def steps(res):
    rows = [line.split()[3:] for line in res.stdout.splitlines() if line.startswith("step ")]
    return np.array([[float(x) for x in row] for row in rows])


def activated_venv_env():
    """What `. .venv/bin/activate` leaves: VIRTUAL_ENV and the venv's bin first on PATH."""
    return clean_env(VIRTUAL_ENV=sys.prefix,
                     PATH=f"{Path(sys.prefix) / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}")


CASES = {
    "activated venv": activated_venv_env,
    "THROWING_ARM_PYTHON only": lambda: clean_env(THROWING_ARM_PYTHON=sys.executable),
    "nothing (the build interpreter)": clean_env,
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_c_host_steps_the_throw_as_armplant_does(host, fmu, case):
    if case == "activated venv" and not IN_VENV:
        pytest.skip("the tests do not run in a virtual environment")
    inputs, want = recorded_throw()
    res = run_host(host, fmu, CASES[case](), inputs, n=len(inputs))
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    got = steps(res)
    assert got.shape == want.shape
    assert np.array_equal(got, want)             # %.17g: the same doubles
    assert want[-1, -1] == STATUS["hit"] and abs(want[-1, -2]) < 0.5
    assert res.stdout.splitlines()[-1] == "done"


def test_outside_a_venv_with_the_base_interpreter(host, fmu):
    """The base interpreter itself (no venv) as THROWING_ARM_PYTHON, if it has the plant's
    dependencies."""
    base = getattr(sys, "_base_executable", sys.executable)
    probe = subprocess.run([base, "-c", "import numpy, exudyn"], capture_output=True,
                           env=clean_env(), timeout=120)
    if probe.returncode != 0:
        pytest.skip(f"{base} has no numpy/exudyn of its own")
    inputs, want = recorded_throw()
    res = run_host(host, fmu, clean_env(THROWING_ARM_PYTHON=base), inputs[:40], n=40)
    assert res.returncode == 0, res.stderr[-3000:]
    assert np.array_equal(steps(res), want[:40])


def test_no_usable_python_is_a_logged_error_and_no_instance(host, fmu, tmp_path):
    res = run_host(host, fmu, clean_env(THROWING_ARM_PYTHON=str(tmp_path / "nowhere" / "python")))
    assert res.returncode == 4, (res.returncode, res.stderr)     # fmi2Instantiate gave NULL
    assert "status fmi2Instantiate NULL" in res.stdout
    assert (f"log 3 logStatusError: ThrowingArm: no usable Python for the plant FMU: "
            f"THROWING_ARM_PYTHON = {tmp_path / 'nowhere' / 'python'}: no such executable"
            in res.stderr)
    # a Python without the plant's dependencies: a venv of the base interpreter with nothing in it
    bare = tmp_path / "bare venv"
    subprocess.run([getattr(sys, "_base_executable", sys.executable), "-m", "venv",
                    "--without-pip", str(bare)], check=True, env=clean_env(), timeout=300)
    res = run_host(host, fmu, clean_env(VIRTUAL_ENV=str(bare)))
    assert res.returncode == 4, (res.returncode, res.stderr)
    assert f"VIRTUAL_ENV (the active virtual environment): $VIRTUAL_ENV/bin/python = {bare}/bin/python" \
        in res.stderr and "cannot import numpy" in res.stderr
    assert "install the plant's dependencies into it" in res.stderr


def test_bad_parameters_in_a_c_host_are_an_error_status_with_the_reason(host, fmu):
    """fmi2Error (3) at exitInitializationMode, the log naming parameter, value and range, also
    with logging off (the harness instantiates with loggingOn = false); the process ends
    normally after freeing the instance (pythonfmu's exit-time double release is avoided)."""
    res = run_host(host, fmu, clean_env(), params=[("link1_length_m", -1.0),
                                                   ("sample_period_s", 5.0)])
    assert res.returncode == 5, (res.returncode, res.stderr[-2000:])
    assert "status fmi2ExitInitializationMode 3" in res.stdout
    assert "log 3 logStatusError: ThrowingArm parameters: PlantConfig.link1_length_m = -1.0 is " \
           "out of range; allowed: (0, 10] m" in res.stderr
    assert "PlantConfig.sample_period_s = 5.0" in res.stderr


def test_a_c_host_may_step_with_any_step_size(host, fmu):
    """5 ms steps (no multiple of the 1.2 ms internal step) are taken in 1 ms internal steps: the
    arm pushed by constant torques stays within the integrator's accuracy of the 6 ms run at the
    common times (angles 1e-5 rad, rates 2e-4 rad/s: each run is within ~1e-4 rad/s of a 0.1 ms
    reference, the RK4 error of the 39 Hz belt mode; tests/plant/test_plant_fmu_steps.py)."""
    p = rigid_parameters(PlantConfig())
    push = (p["Mg1"] + 1.0, p["Mg2"] + 0.3, 0.0, 0)
    a = steps(run_host(host, fmu, clean_env(), [push] * 30, n=30, step=0.005))
    b = steps(run_host(host, fmu, clean_env(), [push] * 25, n=25, step=0.006))
    assert a.shape == (30, 14) and b.shape == (25, 14)
    assert abs(a[-1, 4]) > 0.05                      # it moved
    assert np.max(np.abs(a[5::6, 4:6] - b[4::5, 4:6])) < 1e-5
    assert np.max(np.abs(a[5::6, 6:8] - b[4::5, 6:8])) < 2e-4


def test_libcosims_c_library_runs_the_closed_loop_ssp_as_libcosimpy_does(fmu_file, fmu,
                                                                         tmp_path):
    """A third-party C host: libcosim's C library (libcosimc of the libcosimpy wheel) called from
    tests/system/harness/cosim_ssp_host.c, a process without Python, with only PATH and HOME (the build
    interpreter) or with the activated venv, runs the SSP of both FMUs (in its worker threads):
    the same hit and target error, bit for bit, as libcosimpy in this Python process."""
    libcosimpy = pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from cosim.ssp import build_ssp
    libdir = Path(libcosimpy.__file__).parent / "libcosimc"
    plant_fmu = build_plant_fmu(tmp_path / "ThrowingArm.fmu")
    ssp = build_ssp(tmp_path / "ThrowingRobot.ssp", controller_fmu=fmu_file, plant_fmu=plant_fmu)
    exe = tmp_path / "cosim_ssp_host"
    subprocess.run([os.environ.get("CC", "cc"), "-std=c99", "-O2", "-Wall", "-Werror", "-o",
                    str(exe), str(SSP_HOST), f"-L{libdir}", "-lcosimc",
                    f"-Wl,-rpath,{libdir}"], check=True, capture_output=True, text=True)
    md = read_model_description(str(plant_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    stop_ns = 200 * 6_000_000
    outcomes = []
    for env in [clean_env()] + ([activated_venv_env()] if IN_VENV else []):
        res = subprocess.run([str(exe), str(ssp), str(stop_ns), str(vr["target_error"]),
                              str(vr["hit"])], env=env, capture_output=True, text=True,
                             timeout=600, cwd=tmp_path)
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
        (line,) = [x for x in res.stdout.splitlines() if x.startswith("hit ")]  # libcosim logs too
        _, hit, _, error = line.split()
        outcomes.append((int(hit), float(error)))
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_last_value()
    assert ex.add_observer(observer)
    plant = {s.name.decode(): s.index for s in ex.slave_infos()}["plant"]
    assert ex.simulate_until(stop_ns)
    hit = observer.last_boolean_values(plant, [vr["hit"]])[0]
    error = observer.last_real_values(plant, [vr["target_error"]])[0]
    assert hit and abs(error) < 0.05
    assert outcomes == [(1, error)] * len(outcomes)
