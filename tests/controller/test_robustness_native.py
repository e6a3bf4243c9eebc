"""Native robustness checks of the controller's C code, with the C drivers in tests/controller/harness/
compiled here into a temporary folder (so they run on a fresh clone; no binaries in the repo):

- fuzz_fmi2.c:    random FMI 2 API call sequences (>= 10,000 calls per seed, several seeds) under
                  AddressSanitizer + UndefinedBehaviorSanitizer (-fno-sanitize-recover=all, leak
                  check at exit): no crash, no sanitizer report, every non-OK status logged.
- fuzz_fmi3.c:    the same for the FMI 3 shell (fmi3Functions.c).
- cycles_fmi2.c:  1,000 full instance life cycles under valgrind --leak-check=full: no leak, no
                  invalid access (and a deliberately leaking build is caught, so the check works).
- threads_fmi2.c: 32 instances stepped concurrently from pthreads give the same outputs, bit for
                  bit, as one at a time; once more under ThreadSanitizer.
- states_held.c:  FMU states the host never frees are freed by freeInstance (FMI 2 and FMI 3, under
                  AddressSanitizer's leak check and valgrind); another instance's state is refused
                  by every function; an instance holds at most INSTANCE_MAX_STATES states.
Plus 32 ControllerFMU instances (FMI 2 and FMI 3 binaries from the FMU files) in Python threads:
ctypes releases the GIL during each FMI call, so the calls do overlap.
"""
from __future__ import annotations

import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

from cosim.fmus import build_fmu
from cosim.controller_fmu import ControllerFMU, INPUTS
from cosim.master import run_throw
from cosim.scenario import load_scenario
from plant import ArmPlant

ROOT = Path(__file__).resolve().parents[2]
HARNESS = Path(__file__).resolve().parent / "harness"
CC = shutil.which("gcc") or shutil.which("cc")


def _model_sources(out_dir: Path, fmi_version: int) -> tuple[list[str], list[str]]:
    """The FMU's C files (the generated variables.c into out_dir) and include flags."""
    from cosim.fmus import builder
    b = builder()
    gen = out_dir / "generated"
    b.generate(gen)
    incs = [a for d in b.include_dirs(gen) for a in ("-I", str(d))]
    return [str(p) for p in b.source_paths(fmi_version, gen)], incs


def _compile(driver: str, out: Path, flags: list[str], extra: list[str] = (), shell: str = "fmi2Functions.c") -> Path:
    if CC is None:
        pytest.skip("no C compiler (gcc or cc) on PATH")
    srcs, incs = _model_sources(out.parent, 3 if shell == "fmi3Functions.c" else 2)
    cmd = [CC, "-std=c99", "-D_POSIX_C_SOURCE=200112L", *flags, *incs,
           str(HARNESS / driver), *srcs, "-lm", *extra, "-o", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        probe = subprocess.run([CC, *[f for f in flags if f.startswith("-fsanitize")], "-x", "c", "-", "-o",
                                str(out.with_suffix(".probe"))], input="int main(void){return 0;}",
                               capture_output=True, text=True)
        if probe.returncode != 0:
            pytest.skip(f"{CC} cannot link {' '.join(f for f in flags if f.startswith('-fsanitize'))} here: "
                        f"{probe.stderr.strip()[:300]}")
        pytest.fail(f"compiling {driver} failed:\n{' '.join(cmd)}\n{result.stderr}")
    return out


SANITIZE = ["-g", "-O1", "-fno-omit-frame-pointer", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-Wno-stringop-overflow"]  # GCC 12 false positive under -fsanitize (ASan checks those accesses at run time)
SAN_ENV = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0:exitcode=86",
           "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1:exitcode=87"}


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def fuzzer(request, tmp_path_factory):
    v = request.param
    return _compile(f"fuzz_fmi{v}.c", tmp_path_factory.mktemp("fuzz") / f"fuzz_fmi{v}", SANITIZE,
                    shell=f"fmi{v}Functions.c")


def _env():
    import os
    return {**os.environ, **SAN_ENV}


@pytest.mark.parametrize("seed", [1, 2, 3, 20261213])
def test_random_api_calls_under_asan_ubsan(fuzzer, seed):
    """20,000 random calls per seed: exit 0, no sanitizer output, all statuses seen, a substantial
    number of successful steps (the fuzzer also follows the protocol half of the time)."""
    r = subprocess.run([str(fuzzer), str(seed), "20000"], capture_output=True, text=True, env=_env(), timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr[-4000:]
    assert "Sanitizer" not in r.stderr and "runtime error" not in r.stderr, r.stderr[-4000:]
    stats = dict(kv.split("=") for kv in r.stdout.split())
    stats = {k: int(v) for k, v in stats.items()}
    assert stats["calls"] == 20000 and stats["violations"] == 0
    assert stats["steps"] > 1000 and stats["error"] > 1000 and stats["warning"] > 0
    assert stats["discard"] > 0 or "fmi3" in fuzzer.name  # FMI 3 has no asynchronous status queries
    assert stats["ok"] > 5000


def test_the_fuzzer_sees_a_sanitizer_report(tmp_path):
    """Negative control: a driver with a deliberate heap overflow exits non-zero with a report, so
    a silent pass above means the sanitizers had nothing to say."""
    if CC is None:
        pytest.skip("no C compiler")
    src = tmp_path / "overflow.c"
    src.write_text("#include <stdlib.h>\nint main(int c, char **v){int *p = malloc(4 * sizeof *p); (void)v; "
                   "p[c + 3] = 1; int r = p[0]; free(p); return r;}\n")
    exe = tmp_path / "overflow"
    if subprocess.run([CC, *SANITIZE, str(src), "-o", str(exe)], capture_output=True).returncode != 0:
        pytest.skip("sanitizers cannot link here")
    r = subprocess.run([str(exe)], capture_output=True, text=True, env=_env())
    assert r.returncode in (86, 87) and ("AddressSanitizer" in r.stderr or "runtime error" in r.stderr)


VALGRIND = shutil.which("valgrind")
# The valgrind drivers are linked with -lm and say so (maths/libm.h: direct calls): without it the
# maths are resolved with dlopen("libm.so.6") at instantiation, and the dynamic loader's own
# bookkeeping of that dlopen stays "still reachable" until exit, which --errors-for-leak-kinds=all
# counts. The sanitizer and thread drivers keep the run-time resolution (no define).
LIBM_LINKED = "-DTHROW_LIBM_LINKED"


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed (apt-get install valgrind)")
def test_thousand_life_cycles_leak_nothing_under_valgrind(tmp_path):
    exe = _compile("cycles_fmi2.c", tmp_path / "cycles", ["-g", "-O1", LIBM_LINKED])
    r = subprocess.run([VALGRIND, "-q", "--leak-check=full", "--show-leak-kinds=all", "--errors-for-leak-kinds=all",
                        "--error-exitcode=1", str(exe), "1000"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr[-4000:]
    assert r.stdout.strip() == "cycles=1000 failures=0"
    assert r.stderr.strip() == ""


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed (apt-get install valgrind)")
def test_valgrind_catches_a_deliberate_leak(tmp_path):
    exe = _compile("cycles_fmi2.c", tmp_path / "cycles_leak", ["-g", "-O1", LIBM_LINKED, "-DLEAK_ON_PURPOSE"])
    r = subprocess.run([VALGRIND, "-q", "--leak-check=full", "--error-exitcode=1", str(exe), "3"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 1 and "definitely lost" in r.stderr


STATES_OUT = "cycles=3 held=129 cross_refused=15 limit=1024 failures=0"  # with N = 64


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_states_left_to_free_instance_leak_nothing_under_asan(tmp_path, version):
    """Two instances per cycle hold 43 and 1024 states when they are freed; the host has dropped
    its pointers, so a state freeInstance left behind would be a leak LeakSanitizer reports."""
    exe = _compile("states_held.c", tmp_path / f"states{version}", SANITIZE + [f"-DFMI_VERSION={version}"],
                   shell=f"fmi{version}Functions.c")
    r = subprocess.run([str(exe), "64"], capture_output=True, text=True, env=_env(), timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr[-4000:]
    assert r.stdout.strip() == STATES_OUT
    assert "Sanitizer" not in r.stderr and "runtime error" not in r.stderr, r.stderr[-4000:]


def test_the_leak_check_sees_instances_that_are_not_freed(tmp_path):
    """Negative control: the same driver leaving the last cycle's instances unfreed exits with
    LeakSanitizer's code and names their FMU states (allocated by held_new)."""
    exe = _compile("states_held.c", tmp_path / "states_leak", SANITIZE + ["-DFMI_VERSION=2", "-DLEAK_ON_PURPOSE"])
    r = subprocess.run([str(exe), "64"], capture_output=True, text=True, env=_env(), timeout=300)
    assert r.returncode == 86 and "LeakSanitizer: detected memory leaks" in r.stderr
    assert "held_new" in r.stderr and "instance_new" in r.stderr


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed (apt-get install valgrind)")
@pytest.mark.parametrize("version", [2, 3])
def test_fmu_states_left_to_free_instance_leak_nothing_under_valgrind(tmp_path, version):
    exe = _compile("states_held.c", tmp_path / f"states_vg{version}", ["-g", "-O1", LIBM_LINKED,
                                                                    f"-DFMI_VERSION={version}"],
                   shell=f"fmi{version}Functions.c")
    r = subprocess.run([VALGRIND, "-q", "--leak-check=full", "--show-leak-kinds=all", "--errors-for-leak-kinds=all",
                        "--error-exitcode=1", str(exe), "64"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr[-4000:]
    assert r.stdout.strip() == STATES_OUT
    assert r.stderr.strip() == ""


def test_32_instances_in_pthreads_equal_one_at_a_time(tmp_path):
    exe = _compile("threads_fmi2.c", tmp_path / "threads", ["-O2", "-pthread"], ["-pthread"])
    r = subprocess.run([str(exe), "32"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip() == "threads=32 identical=1 distinct=1 released=32 failures=0"


def test_32_instances_in_pthreads_have_no_data_race(tmp_path):
    exe = _compile("threads_fmi2.c", tmp_path / "threads_tsan", ["-g", "-O1", "-pthread", "-fsanitize=thread"],
                   ["-pthread"])
    import os
    r = subprocess.run([str(exe), "32"], capture_output=True, text=True, timeout=300,
                       env={**os.environ, "TSAN_OPTIONS": "halt_on_error=1:exitcode=88"})
    if "FATAL: ThreadSanitizer" in r.stderr and "memory layout" in r.stderr:
        pytest.skip("ThreadSanitizer cannot run with this kernel's memory layout: " + r.stderr[:200])
    assert r.returncode == 0, r.stdout + r.stderr[-4000:]
    assert "WARNING: ThreadSanitizer" not in r.stderr


@pytest.mark.parametrize("version", [2, 3])
def test_32_fmu_instances_in_python_threads_equal_one_at_a_time(version):
    """The FMU's own shared library (FMI 2 or 3): 32 ControllerFMU instances, each with its own
    initial estimate, replay a recorded throw in 32 threads; outputs equal the sequential run."""
    scenario = load_scenario()
    params = scenario.controller_parameters(2)
    with ControllerFMU(build_fmu()) as ctl:
        inputs = np.column_stack([run_throw(ctl, ArmPlant(scenario.plant), params).column(n) for n in INPUTS])
    fmu = build_fmu(fmi_version=version)
    ctls = [ControllerFMU(fmu, instance_name=f"c{i}") for i in range(32)]
    try:
        def replay(i, out):
            c = ctls[i]
            c.start_throw({**params, "phi1_M11_0": params["phi1_M11_0"] * (1 + 0.01 * i)}, inputs[0])
            for k, u in enumerate(inputs):
                c.sample(k * c.Ts, u)
                c.outputs(into=out[k])

        shape = (len(inputs), len(ctls[0].output_names))
        seq = [np.empty(shape) for _ in ctls]
        for i in range(32):
            replay(i, seq[i])
        par = [np.empty(shape) for _ in ctls]
        threads = [threading.Thread(target=replay, args=(i, par[i])) for i in range(32)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        for i in range(32):
            assert np.array_equal(seq[i], par[i]), i
        assert not np.array_equal(seq[0], seq[1])
    finally:
        for c in ctls:
            c.close()
